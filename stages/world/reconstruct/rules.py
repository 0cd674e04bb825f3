"""The reconstruction as ordered lists of named rules, applied by one loop.

A rule is a small function ``fn(subject, **needs)`` that changes ``subject`` in place (a fixture being
placed, or the dict of a scene's objects); its docstring's first line says which AI2-THOR behaviour it
reproduces. ``needs`` names the fields of the build context it reads, ``when`` a context flag that must
be true for it to run. Rules run in list order: each relies on what the ones before it decided.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass


@dataclass(frozen=True)
class Rule:
    """One reconstruction step: its function, the context fields it is given and the flag it runs under."""

    fn: Callable[..., None]
    needs: tuple[str, ...] = ()
    when: str | None = None

    @property
    def name(self) -> str:
        return self.fn.__name__

    @property
    def reason(self) -> str:
        """The first line of the function's docstring: the AI2-THOR behaviour the rule reproduces."""
        return (self.fn.__doc__ or "").strip().split("\n", 1)[0]


def apply_rules(rules: Iterable[Rule], subject, context) -> None:
    """Apply ``rules`` to ``subject`` in order, each with the ``context`` fields it needs."""
    for rule in rules:
        if rule.when is None or getattr(context, rule.when):
            rule.fn(subject, **{k: getattr(context, k) for k in rule.needs})
