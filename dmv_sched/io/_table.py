"""Fast and exact parsing of the whitespace-separated numeric tables of the UTIAS ``.dat`` files.

A table row is ``STAMP VALUE VALUE ...``: a time stamp in UNIX seconds with a decimal fraction
(``1248444175.103``) followed by ``ncols - 1`` decimal numbers. Comment lines start with ``#``;
blank lines carry no record and are skipped.

Two routes, same result:

- the fast route converts whole columns with numpy, and the stamps exactly to integer
  nanoseconds from their decimal digits (never through a float, which would lose
  nanoseconds at 1e9 s);
- if anything in a file does not fit the fast route, the file is parsed line by line, which
  names every bad line with its 1-based number and why it was rejected.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

#: Largest whole seconds that fit int64 nanoseconds.
_MAX_SECONDS = (2**63 - 1) // 10**9 - 1

#: A number as written in the tables (no hex, no underscores, no nan/inf).
_NUMBER_RE = re.compile(r'[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?', re.ASCII)
#: A time stamp: whole seconds, optionally a fraction of up to 9 digits (ns resolution).
_STAMP_RE = re.compile(r'(\d{1,19})(?:\.(\d*))?', re.ASCII)
#: Any character that the fast route does not accept.
_NOT_FAST_RE = re.compile(r'[^0-9.eE+\- \t\r\n]')

_POW10 = 10 ** np.arange(19, dtype=np.int64)


class LineIssue(NamedTuple):
    """A line of a table that was not accepted.

    Attributes:
        line: 1-based line number in the file.
        reason: ``'malformed_line'`` (wrong column count, not a number, bad stamp) or
            ``'non_finite_value'`` (a number that overflows to infinity).
        detail: what was wrong, quoting the text.

    """

    line: int
    reason: str
    detail: str


@dataclass(frozen=True)
class Table:
    """The accepted rows of a table, in file order.

    Attributes:
        t_ns: (n,) int64 stamps [ns since the UNIX epoch].
        values: (n, ncols - 1) float64 values of the remaining columns.
        lines: (n,) int64 1-based line numbers of the rows in the file.

    """

    t_ns: np.ndarray
    values: np.ndarray
    lines: np.ndarray


def parse_stamp(token: str) -> int:
    """Exact nanoseconds of a decimal seconds stamp like ``'1248444175.103'``.

    Raises:
        ValueError: the token is not a non-negative decimal with at most 9 fraction digits,
            or it does not fit int64 nanoseconds.

    """
    match = _STAMP_RE.fullmatch(token)
    if match is None:
        msg = f'time stamp {token!r} is not decimal seconds like 1248444175.103'
        raise ValueError(msg)
    whole, frac = match.group(1), match.group(2) or ''
    if len(frac) > 9:
        msg = f'time stamp {token!r} has more than 9 decimals (finer than 1 ns)'
        raise ValueError(msg)
    seconds = int(whole)
    if seconds > _MAX_SECONDS:
        msg = f'time stamp {token!r} is too large for int64 nanoseconds'
        raise ValueError(msg)
    return seconds * 10**9 + int(frac.ljust(9, '0'))


def parse_stamps(tokens: list[str] | tuple[str, ...]) -> np.ndarray:
    """Vectorized :func:`parse_stamp` of many tokens; (n,) int64 nanoseconds.

    Raises:
        ValueError: some token is not a valid stamp (the caller then finds which one).

    """
    n = len(tokens)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    try:
        raw = np.array(tokens, dtype='S')
    except UnicodeEncodeError as err:
        msg = 'non-ASCII time stamp'
        raise ValueError(msg) from err
    width = raw.dtype.itemsize
    u = raw.view(np.uint8).reshape(n, width)
    digit = (u >= 48) & (u <= 57)
    dot = u == 46
    pad = u == 0
    col = np.arange(width)[None, :]
    length = width - pad.sum(axis=1)
    ndots = dot.sum(axis=1)
    if not (digit | dot | pad).all() or (pad & (col < length[:, None])).any() or (ndots > 1).any():
        msg = 'a time stamp is not decimal seconds'
        raise ValueError(msg)
    dotpos = np.where(ndots == 1, dot.argmax(axis=1), length)
    if ((dotpos < 1) | (dotpos > 10) | (length - dotpos - 1 > 9)).any():
        msg = 'a time stamp has too many digits'
        raise ValueError(msg)
    d = np.where(digit, u.astype(np.int64) - 48, 0)
    dp = dotpos[:, None]
    # Whole seconds: digit j of the integer part weighs 10^(dotpos - 1 - j).
    sec_exp = dp - 1 - col
    seconds = (d * np.where(col < dp, _POW10[np.clip(sec_exp, 0, 18)], 0)).sum(axis=1)
    # Fraction: digit j after the dot weighs 10^(9 - (j - dotpos)) ns.
    frac_exp = 9 - (col - dp)
    frac = (d * np.where(col > dp, _POW10[np.clip(frac_exp, 0, 18)], 0)).sum(axis=1)
    if (seconds > _MAX_SECONDS).any():
        msg = 'a time stamp is too large for int64 nanoseconds'
        raise ValueError(msg)
    return seconds * 10**9 + frac


def parse_table(text: str, ncols: int) -> tuple[Table, list[LineIssue]]:
    """Parse the text of one table file.

    Args:
        text: whole file content.
        ncols: number of columns of a row, stamp included.

    Returns:
        The accepted rows, and the rejected lines (empty if all were good).

    """
    table = _parse_fast(text, ncols)
    if table is not None:
        return table, []
    numbered = [
        (lineno, line)
        for lineno, line in enumerate(text.split('\n'), start=1)
        if line and not line.isspace() and not line.lstrip().startswith('#')
    ]
    return _parse_slow(numbered, ncols)


def _parse_fast(text: str, ncols: int) -> Table | None:
    """Whole-column conversion; None if the file needs the line-by-line route.

    Only a header of comment lines is allowed; the body must consist of digits, ``.eE+-``,
    blanks, tabs and newlines, with exactly ``ncols`` tokens on every non-blank line.
    """
    # Skip the leading comment/blank lines (the header of the UTIAS files).
    pos, header_lines = 0, 0
    while pos < len(text):
        end = text.find('\n', pos)
        end = len(text) if end < 0 else end
        line = text[pos:end].strip()
        if line and not line.startswith('#'):
            break
        pos, header_lines = end + 1, header_lines + 1
    body = text[pos:]
    if not body.strip():
        return _empty(ncols)
    if '#' in body or _NOT_FAST_RE.search(body):
        return None
    raw = np.frombuffer(body.encode('ascii'), dtype=np.uint8)
    newline = raw == 10
    space = (raw == 32) | (raw == 9) | (raw == 13) | newline
    token_start = ~space
    token_start[1:] &= space[:-1]
    line_of_byte = np.cumsum(newline) - newline
    per_line = np.bincount(line_of_byte[token_start], minlength=int(line_of_byte[-1]) + 1)
    if not np.isin(per_line, (0, ncols)).all():
        return None
    tokens = body.split()
    try:
        t_ns = parse_stamps(tokens[0::ncols])
        values = np.empty((len(t_ns), ncols - 1), dtype=np.float64)
        for k in range(1, ncols):
            values[:, k - 1] = np.array(tokens[k::ncols], dtype=np.float64)
    except ValueError:
        return None
    if not np.isfinite(values).all():
        return None
    lines = np.flatnonzero(per_line == ncols).astype(np.int64) + header_lines + 1
    return Table(t_ns, values, lines)


def _parse_slow(numbered: list[tuple[int, str]], ncols: int) -> tuple[Table, list[LineIssue]]:
    """Line by line, naming each rejected line."""
    issues: list[LineIssue] = []
    stamps: list[int] = []
    values: list[list[float]] = []
    linenos: list[int] = []
    for lineno, line in numbered:
        text = line.strip()
        quoted = repr(text if len(text) <= 80 else text[:77] + '...')
        tokens = text.split()
        if len(tokens) != ncols:
            detail = f'expected {ncols} columns, found {len(tokens)}: {quoted}'
            issues.append(LineIssue(lineno, 'malformed_line', detail))
            continue
        try:
            stamp = parse_stamp(tokens[0])
        except ValueError as err:
            issues.append(LineIssue(lineno, 'malformed_line', f'{err}: {quoted}'))
            continue
        bad = [tok for tok in tokens[1:] if _NUMBER_RE.fullmatch(tok) is None]
        if bad:
            detail = f'{bad[0]!r} is not a decimal number: {quoted}'
            issues.append(LineIssue(lineno, 'malformed_line', detail))
            continue
        row = [float(tok) for tok in tokens[1:]]
        if not all(np.isfinite(row)):
            detail = f'value out of float64 range: {quoted}'
            issues.append(LineIssue(lineno, 'non_finite_value', detail))
            continue
        stamps.append(stamp)
        values.append(row)
        linenos.append(lineno)
    if not stamps:
        return _empty(ncols), issues
    table = Table(
        np.array(stamps, dtype=np.int64),
        np.array(values, dtype=np.float64).reshape(len(stamps), ncols - 1),
        np.array(linenos, dtype=np.int64),
    )
    return table, issues


def _empty(ncols: int) -> Table:
    return Table(
        np.zeros(0, dtype=np.int64),
        np.zeros((0, ncols - 1), dtype=np.float64),
        np.zeros(0, dtype=np.int64),
    )
