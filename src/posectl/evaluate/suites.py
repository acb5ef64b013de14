"""Which cases a bench runs: a cases file, or a built-in suite by name.

A cases file is CSV with the header::

    name,start_x,start_y,start_yaw_deg,goal_x,goal_y,goal_yaw_deg

(metres and degrees, columns in any order), one case per line. Blank lines and
lines whose first field starts with ``#`` are skipped. Every problem is a
:class:`~posectl.errors.ConfigError` with one line naming the file and the line.

Built-in suites: ``reference`` (:data:`posectl.cases.REFERENCE_CASES`, the
reference page's list) and ``random:N:SEED`` (:func:`posectl.cases.random_cases`).
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from ..cases import REFERENCE_CASES, Case, random_cases
from ..errors import ConfigError
from ..schema import finite_number

__all__ = ["CASE_COLUMNS", "Suite", "parse_cases", "read_cases_file", "resolve_suite"]

CASE_COLUMNS = ("name", "start_x", "start_y", "start_yaw_deg", "goal_x", "goal_y", "goal_yaw_deg")
"""The columns a cases file must have (metres, metres, degrees for start and goal)."""

_NUMBER_COLUMNS = CASE_COLUMNS[1:]
_SUITE_NAMES = "reference or random:N:SEED"


@dataclass(frozen=True)
class Suite:
    """A named list of cases.

    Attributes
    ----------
    name : str
        ``reference``, ``random:N:SEED`` or ``cases:FILE``; written to the reports.
    cases : tuple of Case
        The cases, in the order they are reported; names are unique.
    """

    name: str
    cases: tuple[Case, ...]


def parse_cases(text: str, source: str) -> list[Case]:
    """Parse the text of a cases file.

    Parameters
    ----------
    text : str
        The whole file.
    source : str
        The file's name, for error messages.

    Returns
    -------
    list of Case
        The cases in file order.

    Raises
    ------
    ConfigError
        One line naming ``source`` and the line number: no header, a missing,
        unknown or repeated column, a line with the wrong number of fields, an empty
        name, a field that is not a finite number, a repeated name, or no cases.
    """
    where = f"cases file {source!r}"
    expected = "expected the header " + ",".join(CASE_COLUMNS)
    reader = csv.reader(text.splitlines())
    header: list[str] | None = None
    for fields in reader:
        if _skipped(fields):
            continue
        header = [name.strip() for name in fields]
        break
    if header is None:
        raise ConfigError(f"{where}: empty; {expected}")
    header_line = reader.line_num
    _check_header(header, f"{where} line {header_line}", expected)
    index = {name: header.index(name) for name in CASE_COLUMNS}
    cases: list[Case] = []
    first_line: dict[str, int] = {}
    for fields in reader:
        if _skipped(fields):
            continue
        line = reader.line_num
        at = f"{where} line {line}"
        if len(fields) != len(header):
            raise ConfigError(f"{at}: {len(fields)} fields; expected {len(header)} ({expected})")
        name = fields[index["name"]].strip()
        if not name:
            raise ConfigError(f"{at}: empty name; every case needs a unique name")
        if name in first_line:
            raise ConfigError(f"{at}: duplicate name {name!r} (first on line {first_line[name]})")
        first_line[name] = line
        numbers = [finite_number(fields[index[column]], at, column) for column in _NUMBER_COLUMNS]
        start = (numbers[0], numbers[1], numbers[2])
        cases.append(Case(name, start, (numbers[3], numbers[4], numbers[5])))
    if not cases:
        raise ConfigError(f"{where} line {header_line}: no cases after the header")
    return cases


def _skipped(fields: list[str]) -> bool:
    """Blank lines and ``#`` comments carry no case."""
    return not any(field.strip() for field in fields) or fields[0].lstrip().startswith("#")


def _check_header(header: list[str], at: str, expected: str) -> None:
    for name in header:
        if header.count(name) > 1:
            raise ConfigError(f"{at}: column {name!r} appears twice; {expected}")
    missing = [name for name in CASE_COLUMNS if name not in header]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        raise ConfigError(f"{at}: missing column{plural} {', '.join(missing)}; {expected}")
    unknown = [name for name in header if name not in CASE_COLUMNS]
    if unknown:
        raise ConfigError(f"{at}: unknown column {unknown[0]!r}; {expected}")


def read_cases_file(path: Path) -> list[Case]:
    """The cases of the CSV file at ``path`` (see :func:`parse_cases`)."""
    where = f"cases file {str(path)!r}"
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(f"{where}: no such file") from None
    except IsADirectoryError:
        raise ConfigError(f"{where}: is a directory, expected a CSV file") from None
    except OSError as exc:
        raise ConfigError(f"{where}: cannot be read ({exc.strerror})") from None
    try:
        # utf-8-sig: spreadsheets often start their CSV with a byte-order mark.
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ConfigError(f"{where}: not UTF-8 text") from None
    return parse_cases(text, str(path))


def resolve_suite(suite: str | None = None, cases_file: Path | None = None) -> Suite:
    """The suite named ``suite`` or read from ``cases_file`` (``reference`` if neither).

    Parameters
    ----------
    suite : str or None
        ``reference`` or ``random:N:SEED`` (N >= 1 cases, SEED >= 0).
    cases_file : Path or None
        A cases file (see :func:`parse_cases`); not together with ``suite``.
    """
    if suite is not None and cases_file is not None:
        raise ConfigError("--suite and --cases: give one of them, not both")
    if cases_file is not None:
        return Suite(f"cases:{cases_file}", tuple(read_cases_file(cases_file)))
    name = (suite or "reference").strip()
    if name == "reference":
        return Suite(name, REFERENCE_CASES)
    parts = name.split(":")
    if parts[0] != "random":
        raise ConfigError(f"--suite {name!r}: unknown suite; expected {_SUITE_NAMES}")
    if len(parts) != 3:
        raise ConfigError(f"--suite {name!r}: expected random:N:SEED, e.g. random:200:0")
    count = _integer(parts[1], name, "N", minimum=1)
    seed = _integer(parts[2], name, "SEED", minimum=0)
    return Suite(f"random:{count}:{seed}", tuple(random_cases(count, seed)))


def _integer(text: str, suite: str, what: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        value = minimum - 1
    if value < minimum:
        raise ConfigError(f"--suite {suite!r}: {what} = {text!r}; expected an integer >= {minimum}")
    return value
