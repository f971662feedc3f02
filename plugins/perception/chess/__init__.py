"""Chess perception, from camera frames only: the board, occupancy and colours, piece types, the move made.

* :mod:`.board` — the board locator and tracker (:func:`~.board.locate`, :class:`~.board.BoardEstimate`).
* :mod:`.occupancy` — occupancy, hand detection and piece colour (:class:`~.occupancy.BoardState`).
* :mod:`.pieces` and :mod:`.palm_views` — piece-type recognition from palm-camera views.
* :mod:`.moves` — the opponent's move from the states before and after (:func:`~.moves.infer_move`).
* :mod:`.api` — the belief types (board, pieces, occupancy, move) and their blackboard keys.
* :mod:`.behaviours` — ``chess.find_board``, ``chess.pieces``, ``chess.occupancy``, ``chess.moves``.
* :mod:`.evaluation` — evaluations that set scenes up in simulation (off the runtime path).
* :mod:`.plugin` — the hooks and the ``groundling chess`` commands.
"""
