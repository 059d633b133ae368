"""The metric key grammar: the one place that builds and parses the flat keys of metrics.json.

A key is ``<stage>/N<k>/<name>[_<protocol>]/<group>[/<step>]``:

* ``stage``: ``val`` or ``test``; ``k``: the number of samples of the setting (``N1``, ``N20``);
* ``name``: the metric (``minADE``, ``intent_acc``, ``miss_rate``, ...), with the best-of-N
  ``protocol`` appended (``minADE_joint``) for the per-protocol copies of the trajectory metrics;
  a plain ``minADE`` is the run's primary protocol;
* ``group``: a category (``vehicle``, ``lane_change``, ``all``, ...) or an agent type;
* ``step``: only for per-step metrics (``intent_acc_step/vehicle/07``), 1-based, two digits.

Examples: ``test/N20/minADE_joint/vehicle``, ``val/N1/intent_acc_step/vehicle/07``,
``test/N20/intent_confusion/pedestrian``. :class:`~loki_exp.metrics.ForecastMetrics` gives keys
relative to ``<stage>/N<k>/`` (:func:`relative_key`); the system qualifies them (:func:`qualify`).
Keys outside the grammar (``val/loss/total``, ``best/...``, identity fields) do not parse.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable

#: The best-of-N protocols (``loki_exp.metrics.select_by_protocol``), as they appear in key suffixes.
PROTOCOLS: tuple[str, ...] = ("per_agent", "joint", "endpoint")

_SETTING = re.compile(r"N([1-9][0-9]*)")


def protocol_error(value: object, what: str = "best-of-N protocol") -> ValueError:
    """The error for a protocol value outside :data:`PROTOCOLS`, naming ``what`` (the setting)."""
    return ValueError(f"{what}={value!r}; expected one of {PROTOCOLS}")


def check_protocols(protocols: Iterable[str], what: str = "best-of-N protocol") -> None:
    """:func:`protocol_error` unless every protocol is one of :data:`PROTOCOLS` (the one place a
    protocol name is validated; ``what`` names the setting, e.g. ``system.protocol``)."""
    unknown = [p for p in protocols if p not in PROTOCOLS]
    if unknown:
        raise protocol_error(unknown[0] if len(unknown) == 1 else unknown, what)


def best_of_names(num_samples: int) -> tuple[str, str]:
    """Metric names: ADE/FDE for one sample, minADE/minFDE for several (paper Tables 2 and 3)."""
    return ("ADE", "FDE") if num_samples == 1 else ("minADE", "minFDE")


def setting(n: int) -> str:
    """The setting component of ``n`` samples: ``N20``."""
    return f"N{n}"


def setting_samples(component: str) -> int:
    """The number of samples of a setting component (``"N20"`` -> 20); ValueError if it is none."""
    match = _SETTING.fullmatch(component)
    if match is None:
        raise ValueError(f"{component!r} is not a setting component N<k>")
    return int(match.group(1))


def metric_name(name: str, protocol: str | None = None) -> str:
    """``name`` with the protocol suffix: ``minADE_joint``; plain ``name`` when ``protocol`` is None."""
    if protocol is None:
        return name
    check_protocols([protocol])
    return f"{name}_{protocol}"


def relative_key(name: str, group: str, protocol: str | None = None, step: int | None = None) -> str:
    """A key relative to ``<stage>/N<k>/``: ``minADE_joint/vehicle``, ``intent_acc_step/vehicle/07``."""
    key = f"{metric_name(name, protocol)}/{group}"
    return key if step is None else f"{key}/{step:02d}"


def qualify(stage: str, n: int, relative: str) -> str:
    """The full key of a relative one: ``qualify("test", 20, "minADE/all") == "test/N20/minADE/all"``."""
    return f"{stage}/{setting(n)}/{relative}"


def metric_key(stage: str, n: int, name: str, group: str, protocol: str | None = None,
               step: int | None = None) -> str:
    """The full key: ``metric_key("test", 20, "minADE", "vehicle", "joint") == "test/N20/minADE_joint/vehicle"``."""
    return qualify(stage, n, relative_key(name, group, protocol, step))


def step_prefix(stage: str, n: int, name: str, group: str) -> str:
    """The common prefix of a per-step metric's keys: ``test/N1/intent_acc_step/vehicle/``."""
    return metric_key(stage, n, name, group) + "/"


@dataclass(frozen=True)
class MetricKey:
    """A parsed key; ``str(key)`` builds it back."""

    stage: str
    n: int
    name: str
    group: str
    protocol: str | None = None
    step: int | None = None

    def __str__(self) -> str:
        return metric_key(self.stage, self.n, self.name, self.group, self.protocol, self.step)


def split_protocol(name: str) -> tuple[str, str | None]:
    """``"minADE_per_agent"`` -> ``("minADE", "per_agent")``; a name without a protocol suffix -> ``(name, None)``."""
    for protocol in PROTOCOLS:
        suffix = f"_{protocol}"
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)], protocol
    return name, None


def parse(key: str) -> MetricKey:
    """Parse a full key; ValueError when ``key`` is not in the grammar."""
    parts = key.split("/") if isinstance(key, str) else []
    if len(parts) not in (4, 5) or not all(parts):
        raise ValueError(f"{key!r} is not a metric key <stage>/N<k>/<name>[_<protocol>]/<group>[/<step>]")
    stage, component, full_name, group, *rest = parts
    n = setting_samples(component)
    step = None
    if rest:
        if not rest[0].isdigit():
            raise ValueError(f"{key!r}: the step {rest[0]!r} is not a number")
        step = int(rest[0])
    name, protocol = split_protocol(full_name)
    return MetricKey(stage, n, name, group, protocol, step)


def try_parse(key: object) -> MetricKey | None:
    """:func:`parse`, or None for anything that is not a metric key (loss keys, identity fields, non-strings)."""
    if not isinstance(key, str):
        return None
    try:
        return parse(key)
    except ValueError:
        return None


def sample_settings(keys: Iterable[object], stage: str) -> list[int]:
    """The sorted numbers of samples ``k`` of the ``stage`` metric keys among ``keys``."""
    return sorted({parsed.n for parsed in map(try_parse, keys) if parsed is not None and parsed.stage == stage})
