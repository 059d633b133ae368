"""The metric key grammar (loki_exp.metric_keys): build and parse round trips, known keys."""

from __future__ import annotations

import warnings

import pytest

from loki_exp import metric_keys as mk
from loki_exp.metric_keys import PROTOCOLS, best_of_names

KNOWN = {
    "test/N20/minADE_joint/vehicle": mk.MetricKey("test", 20, "minADE", "vehicle", "joint"),
    "test/N20/minFDE_per_agent/lane_change": mk.MetricKey("test", 20, "minFDE", "lane_change", "per_agent"),
    "val/N20/minADE/all": mk.MetricKey("val", 20, "minADE", "all"),
    "test/N1/ADE/pedestrian": mk.MetricKey("test", 1, "ADE", "pedestrian"),
    "val/N1/intent_acc_step/vehicle/07": mk.MetricKey("val", 1, "intent_acc_step", "vehicle", step=7),
    "test/N20/intent_confusion/pedestrian": mk.MetricKey("test", 20, "intent_confusion", "pedestrian"),
    "test/N20/brier_minFDE/all": mk.MetricKey("test", 20, "brier_minFDE", "all"),
    "test/N20/kde_nll/turn": mk.MetricKey("test", 20, "kde_nll", "turn"),
    "test/N1/count/all": mk.MetricKey("test", 1, "count", "all"),
}


@pytest.mark.parametrize("key", sorted(KNOWN))
def test_known_keys_parse_and_build_back(key: str) -> None:
    parsed = mk.parse(key)
    assert parsed == KNOWN[key]
    assert str(parsed) == key
    assert mk.metric_key(parsed.stage, parsed.n, parsed.name, parsed.group, parsed.protocol, parsed.step) == key


@pytest.mark.parametrize("protocol", (None,) + PROTOCOLS)
@pytest.mark.parametrize("name", ["minADE", "minFDE", "ADE", "intent_acc", "miss_rate", "brier_minFDE"])
@pytest.mark.parametrize("n", [1, 5, 20, 100])
def test_build_parse_round_trip(n: int, name: str, protocol: str | None) -> None:
    key = mk.metric_key("val", n, name, "lane_change", protocol)
    assert mk.parse(key) == mk.MetricKey("val", n, name, "lane_change", protocol)
    assert mk.qualify("val", n, mk.relative_key(name, "lane_change", protocol)) == key


def test_steps_are_two_digits_and_sort_by_number() -> None:
    keys = [mk.metric_key("test", 1, "intent_acc_step", "vehicle", step=s) for s in (10, 2, 1)]
    assert keys[1] == "test/N1/intent_acc_step/vehicle/02"
    assert all(k.startswith(mk.step_prefix("test", 1, "intent_acc_step", "vehicle")) for k in keys)
    assert sorted(mk.parse(k).step for k in keys) == [1, 2, 10]


@pytest.mark.parametrize("key", ["val/loss/total", "best/val/N20/minADE/all", "experiment", "test/N20/minADE",
                                 "test/N20/minADE/all/x", "test/20/minADE/all", "test/N0/ADE/all", "test//ADE/all"])
def test_keys_outside_the_grammar_do_not_parse(key: str) -> None:
    with pytest.raises(ValueError):
        mk.parse(key)
    assert mk.try_parse(key) is None
    assert mk.try_parse(3) is None


def test_sample_settings_and_names() -> None:
    keys = ["test/N20/minADE/all", "test/N1/ADE/all", "val/N5/minADE/all", "val/loss/total", "seed", 7]
    assert mk.sample_settings(keys, "test") == [1, 20]
    assert mk.sample_settings(keys, "val") == [5]
    assert mk.setting(20) == "N20" and mk.setting_samples("N20") == 20
    assert best_of_names(1) == ("ADE", "FDE") and best_of_names(20) == ("minADE", "minFDE")
    with pytest.raises(ValueError):
        mk.metric_name("minADE", "best")


def test_forecast_metrics_keys_are_in_the_grammar() -> None:
    """Every key ForecastMetrics gives, qualified, parses and builds back to itself."""
    from loki_exp.metrics import ForecastMetrics

    for n in (1, 20):
        metrics = ForecastMetrics(n, horizon=3, protocol="per_agent", extra_protocols=PROTOCOLS)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            keys = [mk.qualify("test", n, k) for k in metrics.results()]
        assert keys and all(str(mk.parse(k)) == k for k in keys)
        protocols = {mk.parse(k).protocol for k in keys}
        assert protocols == ({None} | set(PROTOCOLS) if n > 1 else {None})


def test_protocol_validation_names_the_setting() -> None:
    mk.check_protocols(PROTOCOLS, "system.extra_protocols")  # all known: no error
    with pytest.raises(ValueError, match=r"^system.protocol='best'; expected one of \('per_agent'"):
        mk.check_protocols(["best"], "system.protocol")
    with pytest.raises(ValueError, match=r"^system.extra_protocols=\['a', 'b'\]; expected"):
        mk.check_protocols(["joint", "a", "b"], "system.extra_protocols")
    with pytest.raises(ValueError, match=r"^best-of-N protocol='x'"):
        mk.metric_name("minADE", "x")
