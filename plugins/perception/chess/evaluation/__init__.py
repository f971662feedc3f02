"""Off the runtime path: evaluation, corpus and scenario code, imported only by the commands that run them."""
