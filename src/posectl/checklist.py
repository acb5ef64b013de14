"""One line of a checker's report (``posectl doctor``, ``posectl check-controller``):
a mark, what was checked, what was found and, for a failure, what to do."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["FAIL", "PASS", "SKIP", "Check"]

PASS, FAIL, SKIP = "✓", "✗", "–"


@dataclass(frozen=True)
class Check:
    """One line of a checker's report.

    Attributes
    ----------
    mark : str
        ``✓`` passed, ``✗`` failed, ``–`` not run (and why is said).
    name : str
        What was checked.
    detail : str
        What was found, and for a failure what to do.
    """

    mark: str
    name: str
    detail: str

    @property
    def failed(self) -> bool:
        return self.mark == FAIL

    def line(self) -> str:
        return f"{self.mark} {self.name}: {self.detail}"
