"""Published ETH/UCY numbers (minADE20 / minFDE20 in metres, 8 observed, 12 predicted frames), from
the papers' tables as collected in ``reference/baselines.md`` §1 (and S-GAN's MODEL_ZOO, the
official code's own retraining, which differs from its paper), each with the best-of-20 protocol
its evaluation code uses. They are quoted next to our reruns, never mixed into our means."""

from __future__ import annotations

# The split names are loki_exp.data.schema.ETHUCY_SPLITS; every entry below has all five.

#: name -> (protocol, {split: (minADE, minFDE)}); AVG is the mean of the five splits.
PUBLISHED_ETHUCY: dict[str, tuple[str, dict[str, tuple[float, float]]]] = {
    "S-GAN 20V-20 (paper Tab. 1)": ("joint", {
        "eth": (0.81, 1.52), "hotel": (0.72, 1.61), "univ": (0.60, 1.26), "zara1": (0.34, 0.69), "zara2": (0.42, 0.84)}),
    "S-GAN 20V-20 (repo MODEL_ZOO)": ("joint", {  # the official code retrained by its authors
        "eth": (0.71, 1.29), "hotel": (0.48, 1.02), "univ": (0.56, 1.18), "zara1": (0.34, 0.69), "zara2": (0.31, 0.64)}),
    "S-GAN-P 20VP-20 (paper Tab. 1)": ("joint", {
        "eth": (0.87, 1.62), "hotel": (0.67, 1.37), "univ": (0.76, 1.52), "zara1": (0.35, 0.68), "zara2": (0.42, 0.84)}),
    "Social-STGCNN (paper Tab. 1)": ("per_agent", {
        "eth": (0.64, 1.11), "hotel": (0.49, 0.85), "univ": (0.44, 0.79), "zara1": (0.34, 0.53), "zara2": (0.30, 0.48)}),
    "PECNet (paper Tab. 2)": ("endpoint", {
        "eth": (0.54, 0.87), "hotel": (0.18, 0.24), "univ": (0.35, 0.60), "zara1": (0.22, 0.39), "zara2": (0.17, 0.30)}),
}

#: The LOKI paper's Tables 2 (N = 1) and 3 (N = 20) on the real LOKI data: method -> category ->
#: (ADE, FDE) in metres (Girase et al., ICCV 2021; S-GAN is in Table 3 only). The claims table
#: (``loki_exp.results.claims``) reads the paper's side of each claim from here.
PUBLISHED_LOKI: dict[int, dict[str, dict[str, tuple[float, float]]]] = {
    1: {
        "stgcnn": {"pedestrian": (0.96, 1.98), "vehicle": (3.03, 7.01), "lane_change": (4.41, 10.17), "turn": (3.48, 8.15)},
        "evolvegraph": {"pedestrian": (0.83, 1.49), "vehicle": (2.58, 6.63), "lane_change": (2.96, 7.92), "turn": (3.13, 7.85)},
        "pecnet": {"pedestrian": (0.79, 1.31), "vehicle": (2.52, 6.34), "lane_change": (2.78, 7.60), "turn": (2.97, 7.44)},
        "ours": {"pedestrian": (0.61, 1.38), "vehicle": (2.37, 6.20), "lane_change": (2.93, 7.88), "turn": (2.76, 7.26)},
        "ours_ic": {"pedestrian": (0.56, 1.24), "vehicle": (2.23, 5.80), "lane_change": (2.47, 6.78), "turn": (2.69, 7.03)},
        "ours_ic_sg": {"pedestrian": (0.55, 1.21), "vehicle": (2.24, 5.82), "lane_change": (2.52, 6.71), "turn": (2.69, 7.02)},
    },
    20: {
        "sgan": {"pedestrian": (1.04, 2.18), "vehicle": (3.57, 8.05), "lane_change": (3.50, 8.41), "turn": (3.75, 9.01)},
        "stgcnn": {"pedestrian": (0.63, 1.01), "vehicle": (2.28, 4.46), "lane_change": (3.00, 6.09), "turn": (2.68, 5.71)},
        "evolvegraph": {"pedestrian": (0.55, 0.79), "vehicle": (1.72, 3.41), "lane_change": (1.86, 3.39), "turn": (2.25, 4.32)},
        "pecnet": {"pedestrian": (0.51, 0.70), "vehicle": (1.59, 3.05), "lane_change": (1.62, 2.85), "turn": (1.96, 4.07)},
        "ours": {"pedestrian": (0.36, 0.70), "vehicle": (1.33, 3.09), "lane_change": (1.42, 3.30), "turn": (1.54, 3.59)},
        "ours_ic": {"pedestrian": (0.37, 0.71), "vehicle": (1.20, 2.63), "lane_change": (1.26, 2.70), "turn": (1.45, 3.24)},
        "ours_ic_sg": {"pedestrian": (0.34, 0.64), "vehicle": (1.18, 2.64), "lane_change": (1.22, 2.71), "turn": (1.40, 3.13)},
    },
}
