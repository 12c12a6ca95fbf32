"""Which column of a table is the time, the current, the voltage.

Names are compared by their *base*: lower case, the stated unit removed
(:func:`socbounds.signals.units.stated_unit`), ``_``/``-``/``<>`` read as spaces.
Each signal has ranked groups of names; the best group with a match wins, and two
matches in that group are an error naming both and the option that picks one
(``--voltage-column`` / ``voltage_column=``): ``Charge voltage limit [V]`` beside
``Cell voltage [V]`` is such a case, never a silent pick. A lone candidate that
names a limit or a setting (``Charge voltage limit [V]``, ``Current setpoint``) is
not taken either: an error asks for the option.

Time: the total test time (``Test Time``, ``Total Time``, ``Elapsed time``, Maccor's
``Test (Sec)``), then a
plain ``Time``/``t``, then any other name with ``time`` in it; per-step or per-cycle
times (``Step Time``, ``Cycle time``) are never taken when another exists;
absolute clocks (``Unix Time``, ``Date Time``, ``Timestamp``, ``Realtime``,
``DPt Time``) only when no elapsed time exists (they are converted to elapsed
seconds by :mod:`socbounds.signals.timestamps`). A name written as one word
(``RunTime``, ``Testtime``, ``StepTime``) is read as its two words.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

from socbounds.errors import InputError
from socbounds.signals.units import stated_unit

#: exact base names, best group first
EXACT: dict[str, tuple[frozenset[str], ...]] = {
    # German and French exports (Digatron, BaSyTec, Neware-DE): Gesamtzeit, Prüfzeit, Temps
    "time": (frozenset({"test time", "total time", "elapsed time", "time elapsed", "run time",
                        "testtime", "totaltime", "test time s", "gesamtzeit", "prüfzeit",
                        "pruefzeit", "testzeit", "programmzeit", "temps total",
                        "temps écoulé", "temps ecoule"}),
             # (not "temps": in English exports it is short for temperatures)
             frozenset({"time", "t", "elapsed", "time s", "zeit"})),
    # (then a BMS's and Gamry's short names: VBAT_mV, IBAT_mA, Vf, Im)
    "current": (frozenset({"current", "i", "amps", "cell current", "current a", "strom",
                           "courant"}),
                frozenset({"ibat", "icell", "i cell", "i bat", "im"})),
    # (BioLogic's three-electrode cell voltage, working minus counter: "Ewe-Ece/V", before
    # the working electrode's own "Ewe/V", against the reference)
    "voltage": (frozenset({"voltage", "v", "volts", "terminal voltage", "ecell", "u",
                           "spannung", "tension", "ewe ece"}),
                frozenset({"ewe", "vbat", "ubat", "vcell", "v cell", "v bat", "vf"})),
}
#: a word any other candidate must contain
WORDS = {"time": ("time", "zeit"), "current": ("current", "amps", "strom"),
         "voltage": ("voltage", "volts", "potential", "spannung")}
#: words of a time column that is per step or per cycle (Schrittzeit, Zykluszeit: whole)
STEP_WORDS = ("step", "cycle", "segment", "loop", "schritt", "schrittzeit", "zyklus",
              "zykluszeit", "étape", "etape")
#: words of a time column that is a wall clock
CLOCK_WORDS = ("unix", "epoch", "date", "datetime", "timestamp", "stamp", "realtime", "real",
               "clock", "dpt", "absolute", "abs", "system", "utc", "wall", "ts", "datum",
               "uhrzeit", "zeitstempel", "heure", "horodatage")
#: words of a column that holds a limit or a setting, not a measurement
SETTING_WORDS = ("limit", "limits", "setpoint", "set", "target", "max", "min", "maximum",
                 "minimum", "cutoff", "cut", "threshold", "nominal", "rated", "range",
                 "upper", "lower", "command", "demand", "request", "requested", "control")
#: the option that names each signal's column
OPTION = {"time": "--time-column / time_column=", "current": "--current-column / current_column=",
          "voltage": "--voltage-column / voltage_column="}
_SPLIT = re.compile(r"[\s_\-<>.,:;~]+")


#: a time column's name written as one word (``RunTime``, ``Testtime``, ``StepTime``,
#: ``RelTime``): read as its two words
_TIME_COMPOUND = re.compile(r"^(run|test|total|elapsed|rel|relative|step|cycle|real|system|"
                            r"sys|date|abs)time$")


def base_name(column: object, signal: str) -> str:
    """Lower-case base name of a column: unit removed, separators as single spaces."""
    base, _ = stated_unit(str(column), signal)
    words = [w for w in _SPLIT.split(base.lower()) if w]
    if signal == "time":
        words = [_TIME_COMPOUND.sub(r"\1 time", w) for w in words]
    return " ".join(words)


def is_clock(column: object) -> bool:
    """Whether a time column's name says it holds wall-clock time."""
    words = base_name(column, "time").split()
    return any(w in CLOCK_WORDS for w in words) or "datetime" in "".join(words)


def _groups(columns: list[str], signal: str) -> list[list[str]]:
    bases = {c: base_name(c, signal) for c in columns}
    groups: list[list[str]] = [[c for c in columns if bases[c] in names]
                               for names in EXACT[signal]]
    if signal == "time":  # Maccor's ``Test (Sec)``: "test" with a time unit is the test time
        groups[0] += [c for c in columns if bases[c] == "test"
                      and stated_unit(c, "time")[1] is not None]
    named = {c for g in groups for c in g}
    # the exact name with qualifiers after it: ``I_A_positive_discharge``
    first = set().union(*EXACT[signal])
    groups.append([c for c in columns if c not in named
                   and bases[c].split(" ")[0] in first and len(bases[c].split()) > 1
                   and not (signal == "time" and _step_or_clock(bases[c]))])
    named |= set(groups[-1])
    others = [c for c in columns if c not in named
              and any(w in bases[c].split() for w in WORDS[signal])]
    if signal == "time":
        groups.append([c for c in others if not _step_or_clock(bases[c])])
        groups.append([c for c in others if is_clock(c) and not _is_step(bases[c])])
    else:
        groups.append(others)
    if signal == "time":  # the wall clocks by name alone (``Timestamp``, ``Date``)
        groups.append([c for c in columns if c not in named and c not in others
                       and is_clock(c)])
    return groups


#: two Latin-1 letters or signs in a row: another encoding's bytes read as Latin-1 (GBK's
#: "总时间" reads "×ÜÊ±¼ä"; German and French names have one at a time)
_MOJIBAKE = re.compile(r"[\u0080-\u00ff]{2,}")


def _is_step(base: str) -> bool:
    return any(w in base.split() for w in STEP_WORDS)


def _step_or_clock(base: str) -> bool:
    words = base.split()
    return _is_step(base) or any(w in CLOCK_WORDS for w in words)


def choose_column(columns: Iterable[object], signal: str, path: str | Path) -> str:
    """The column of ``signal`` in a table with these column names.

    Raises
    ------
    InputError
        No candidate (naming the columns and the option), two candidates of the
        same rank (naming both and the option), or only per-step times.
    """
    names = [str(c) for c in columns]
    for group in _groups(names, signal):
        if len(group) == 1:
            if any(w in SETTING_WORDS for w in base_name(group[0], signal).split()):
                raise InputError(
                    f"{path}: the only {signal} column, {group[0]!r}, looks like a limit or a "
                    f"setting, not a measurement: if it is the measured {signal}, name it "
                    f"with {OPTION[signal]}"
                )
            measured = [c for c in names if base_name(c, signal) == "measured voltage"]
            if signal == "voltage" and measured and group[0] not in measured:
                from socbounds.signals.notices import notice

                notice(f"{path}: the voltage is read from {group[0]!r}; {measured[0]!r} "
                       "beside it (socbounds simulate's noisy voltage) is not: "
                       f"{OPTION[signal]} {measured[0]!r} to estimate on it")
            return group[0]
        if len(group) > 1:
            raise InputError(
                f"{path}: several columns could be the {signal} ({', '.join(map(repr, group))}); "
                f"pick one with {OPTION[signal]}"
            )
    steps = [c for c in names if signal == "time" and "time" in base_name(c, signal).split()
             and _is_step(base_name(c, signal))]
    if steps:
        raise InputError(
            f"{path}: the only time columns are per-step or per-cycle times "
            f"({', '.join(map(repr, steps))}); the time axis must be the total test time: "
            f"name it with {OPTION[signal]}"
        )
    garbled = [c for c in names if _MOJIBAKE.search(c)]
    hint = (f" (its names look garbled, {garbled[0]!r}: a file in another encoding than "
            "UTF-8 or Latin-1, such as Chinese GBK? save it as UTF-8)" if garbled else "")
    raise InputError(
        f"{path}: no {signal} column found among {names}; name it with "
        f"{OPTION[signal]}{hint}"
    )
