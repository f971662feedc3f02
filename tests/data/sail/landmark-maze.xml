<?xml version="1.0"?>
<!-- A 4 by 3 maze for the RCL landmark tests (ours, in the SAIL corpus's map format).
     SAIL y grows southwards: heading 0 is north (y - 1), 90 east (x + 1).

       0,0 - 1,0 - 2,0 - 3,0        brick floor along the top row, fish paintings on its first two halls
              |                     wood floor, tower paintings
       0,1 - 1,1 - 2,1 - 3,1        blue / butterfly west of 2,1; grass / tower east of it
              |           |
             1,2 - 2,2   3,2        concrete down from 1,1, gravel to 2,2; flower / fish down to 3,2

     Shapes: 0,0 3,0 0,1 2,2 3,2 dead ends; 2,0 2,1 straight; 3,1 1,2 corners; 1,0 a t; 1,1 four ways.
-->
<map name="Landmarks" xplus="90" xminus="270" yminus="0" yplus="180">
	<node x="0" y="0" id="1" item="sofa" />
	<node x="1" y="0" item="" />
	<node x="2" y="0" item="lamp" />
	<node x="3" y="0" item="hatrack" />
	<node x="0" y="1" item="" />
	<node x="1" y="1" id="2" item="easel" />
	<node x="2" y="1" item="" />
	<node x="3" y="1" item="chair" />
	<node x="1" y="2" item="" />
	<node x="2" y="2" item="barstool" />
	<node x="3" y="2" item="" />
	<edge node1="0,0" node2="1,0" wall="fish" floor="brick" />
	<edge node1="1,0" node2="2,0" wall="fish" floor="brick" />
	<edge node1="2,0" node2="3,0" wall="" floor="brick" />
	<edge node1="1,0" node2="1,1" wall="tower" floor="wood" />
	<edge node1="0,1" node2="1,1" wall="butterfly" floor="blue" />
	<edge node1="1,1" node2="2,1" wall="butterfly" floor="blue" />
	<edge node1="2,1" node2="3,1" wall="tower" floor="grass" />
	<edge node1="3,1" node2="3,2" wall="fish" floor="flower" />
	<edge node1="1,1" node2="1,2" wall="" floor="concrete" />
	<edge node1="1,2" node2="2,2" wall="" floor="gravel" />
</map>
