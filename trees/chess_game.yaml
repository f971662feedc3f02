name: chess_game
description: >
  A whole game of chess on the physical board: find the board and learn the
  set from the initial position; then, move by move, either choose a reply
  with the engine, make it with the arm (captures to the graveyard, castling,
  en passant, promotions from the spare area), check it with the camera and
  ask for help when it went wrong, or wait for the opponent's hand to come and
  go, infer the move and check it is legal (and have an illegal one put back).
  Every move is said aloud; the end (mate, stalemate, draws) is detected and
  the PGN written. Example (a simulated arm and opponent):
  groundling chess play --opponent simhuman
  The selectors keep memory: a step that has failed (an illegal move seen) is
  not tried again while its fallback (putting it back) runs.
root:
  sequence:
    - do: chessplay.setup
      with: {robot_plays: white, engine: auto, skill: 5}
    - selector:
        - repeat:
            sequence:
              - invert:
                  do: chessplay.game_over
              - selector:
                  - sequence:
                      - do: chessplay.robot_to_move
                      - do: chessplay.choose_reply
                      - selector:
                          - do: chessplay.execute
                          - do: chessplay.ask_for_help
                        memory: true
                        name: move the pieces, or get help
                      - do: chessplay.commit
                    name: the robot's move
                  - sequence:
                      - invert:
                          do: chessplay.robot_to_move
                      - do: chessplay.wait_for_opponent
                      - selector:
                          - do: chessplay.take_opponent_move
                          - do: chessplay.correct_illegal
                        memory: true
                        name: a legal move, or put it back
                    name: the opponent's move
                memory: true
                name: one move
          times: -1
          name: move by move until the game ends
        - do: chessplay.finish
      memory: true
      name: play, then say how it ended
