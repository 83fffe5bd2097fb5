"""The ``rampgis query`` rules as QGIS expressions (and as plain Python, to check them).

Semantics (``rampgis/gis/query.py``): every filter given must hold (AND); inside one
filter a list is any-of: a ramp whose ``status`` is one of the statuses; one of the
features among the letters of its ``failed_features`` (``"A,C"``), or all of them with
*all_features*. Spatial filters test the ramp's anchor, its outline's centroid (or its
``lon`` / ``lat`` when it has no outline), boundary included.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

__all__ = ["STATUSES", "FEATURES", "quote_literal", "status_expression", "feature_expression",
           "combine", "attribute_expression", "failed_set", "matches"]

#: Ramp statuses of the GeoPackage contract, in the order the Processing enum shows them.
STATUSES: tuple[str, ...] = ("compliant", "non_compliant", "review", "qc_failed")
#: Feature letters of form CEM-5773ADE.
FEATURES: tuple[str, ...] = tuple("ABCDEFGHIJKLMN")


def quote_literal(text: str) -> str:
    """*text* as a QGIS expression string literal.

    >>> quote_literal("it's")
    "'it''s'"
    """
    return "'" + str(text).replace("\\", "\\\\").replace("'", "''") + "'"


def _checked(values: Iterable[str] | None, allowed: Sequence[str], what: str,
             upper: bool = False) -> list[str]:
    out = []
    for v in values or ():
        v = str(v).strip()
        v = v.upper() if upper else v
        if not v:
            continue
        if v not in allowed:
            raise ValueError(f"unknown {what} {v!r}; choose from {', '.join(allowed)}")
        if v not in out:
            out.append(v)
    return out


def status_expression(statuses: Iterable[str] | None) -> str | None:
    """``"status" IN (...)``, or ``None`` when no status is asked for.

    >>> status_expression(["non_compliant", "review"])
    '"status" IN (\\'non_compliant\\', \\'review\\')'
    """
    names = _checked(statuses, STATUSES, "status")
    if not names:
        return None
    return '"status" IN (' + ", ".join(quote_literal(n) for n in names) + ")"


def feature_expression(features: Iterable[str] | None, all_features: bool = False) -> str | None:
    """Whether one (or every) feature letter is among ``failed_features``.

    The field is split on commas and each part trimmed, as the library does; NULL is an
    empty list.

    >>> print(feature_expression(["A"]))  # doctest: +NORMALIZE_WHITESPACE
    array_contains(array_foreach(string_to_array(coalesce("failed_features", ''), ','),
    trim(@element)), 'A')
    """
    letters = _checked(features, FEATURES, "feature", upper=True)
    if not letters:
        return None
    failed = ("array_foreach(string_to_array(coalesce(\"failed_features\", ''), ','), "
              "trim(@element))")
    if len(letters) == 1:
        return f"array_contains({failed}, {quote_literal(letters[0])})"
    wanted = "array(" + ", ".join(quote_literal(f) for f in letters) + ")"
    fn = "array_all" if all_features else "array_intersect"
    return f"{fn}({failed}, {wanted})"


def combine(parts: Iterable[str | None]) -> str | None:
    """The AND of the non-empty *parts* (``None`` when there is none).

    >>> combine(['"a" = 1', None, '"b" = 2'])
    '("a" = 1) AND ("b" = 2)'
    """
    kept = [p for p in parts if p]
    if not kept:
        return None
    return " AND ".join(f"({p})" for p in kept)


def attribute_expression(statuses: Iterable[str] | None = None,
                         features: Iterable[str] | None = None,
                         all_features: bool = False) -> str | None:
    """The attribute part of a selection: status any-of AND failed feature any-of (or all)."""
    return combine([status_expression(statuses), feature_expression(features, all_features)])


def failed_set(failed_features: str | None) -> set[str]:
    """The letters of a ``failed_features`` value.

    >>> sorted(failed_set(" A, C,"))
    ['A', 'C']
    """
    if failed_features is None:
        return set()
    return {f.strip() for f in str(failed_features).split(",") if f.strip()}


def matches(status: str | None, failed_features: str | None, *,
            statuses: Iterable[str] | None = None, features: Iterable[str] | None = None,
            all_features: bool = False) -> bool:
    """The attribute filters on one ramp, in plain Python (the reference of the expressions).

    >>> matches("non_compliant", "A,C", statuses=["non_compliant"], features=["C"])
    True
    >>> matches("review", "", features=["A"])
    False
    """
    st = _checked(statuses, STATUSES, "status")
    if st and status not in st:
        return False
    feats = set(_checked(features, FEATURES, "feature", upper=True))
    if feats:
        failed = failed_set(failed_features)
        return feats <= failed if all_features else bool(feats & failed)
    return True
