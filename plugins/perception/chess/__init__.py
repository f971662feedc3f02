"""Chess perception, from camera frames only: the board, occupancy and colours, piece types, the move made.

* :mod:`.board` — the board locator and tracker (:func:`~.board.locate`, :class:`~.board.BoardEstimate`).
* :mod:`.occupancy` — occupancy, hand detection and piece colour (:class:`~.occupancy.BoardState`).
* :mod:`.pieces` and :mod:`.palm_views` — piece-type recognition from palm-camera views.
* :mod:`.moves` — the opponent's move from the states before and after (:func:`~.moves.infer_move`).
* :mod:`.occupancy_eval`, :mod:`.move_eval`, :mod:`.piece_eval` — evaluations that set scenes up in simulation.
* :mod:`.plugin` — the ``groundling chess`` commands.
"""
