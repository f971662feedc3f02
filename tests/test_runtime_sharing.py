"""What a runtime closes when it closes: what it made, not what it was lent."""

from __future__ import annotations

from groundling.runtime import Runtime


class _Client:
    def __init__(self) -> None:
        self.closed = False

    def close(self) -> None:
        self.closed = True


def test_a_runtime_closes_what_it_shares_but_not_what_it_was_lent():
    lent, owned = _Client(), _Client()
    for _game in range(2):  # one runtime per game around one long-lived client, as a match does
        with Runtime.create(discover=False) as runtime:
            assert runtime.lend("arm.client", lent) is lent
            assert runtime.shared("arm.client", _Client) is lent
            runtime.shared("game", lambda: owned)
        assert not lent.closed
        assert owned.closed
