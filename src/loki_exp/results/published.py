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
