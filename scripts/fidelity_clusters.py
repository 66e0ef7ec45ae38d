"""How each world drains clustered layouts: where the clustered completion times part.

Reads results files (ARGoS's and ours, as `forage report` does) and, for the clustered
trials of 48 resources (four 4 x 3 clusters, placed one after the other, so resource i
belongs to cluster i // 12), prints per world the medians over layouts of:

* each cluster's first pick-up, in the order the clusters were found;
* the last-found cluster's first six pick-ups (from its first) and its last six;
* the longest wait for a cluster's last resource after its eleventh.

    python scripts/fidelity_clusters.py experiments/fidelity/results/{ours,profile,argos}.parquet
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from experiments import fidelity  # noqa: E402

CLUSTER = 12  # 48 resources in four clusters


def drain(times: np.ndarray) -> dict[str, float]:
    """One trial's cluster figures from its per-resource delivery times."""
    clusters = np.sort(times.reshape(-1, CLUSTER), axis=1)
    order = np.argsort(clusters[:, 0])  # by when each was found
    last = clusters[order[-1]]
    row = {f"found {k + 1}": clusters[c, 0] for k, c in enumerate(order)}
    row["last: first 6"] = last[5] - last[0]
    row["last: last 6"] = last[-1] - last[5]
    row["longest last wait"] = float(np.max(clusters[:, -1] - clusters[:, -2]))
    row["completion"] = float(clusters[:, -1].max())
    return row


def table(frame: pd.DataFrame) -> pd.DataFrame:
    frame = fidelity._prepare(frame)
    frame = frame[(frame["distribution"] == "clustered") & (frame["resources"] == 4 * CLUSTER) & ~frame["censored"]]
    frame["world"] = np.where(frame["is_argos"], "ARGoS", frame["world"])
    rows = []
    for world, g in frame.groupby("world", sort=True):
        figures = pd.DataFrame([drain(np.asarray(t, dtype=float)) for t in g["collection_times_s"]])
        rows.append({"world": world, "trials": len(g), **figures.median().to_dict()})
    return pd.DataFrame(rows)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("files", nargs="+")
    args = ap.parse_args(argv)
    out = table(pd.concat([pd.read_parquet(f) for f in args.files], ignore_index=True))
    print("Clustered layouts, medians over layouts (simulated seconds)\n")
    print("| " + " | ".join(out.columns) + " |")
    print("|" + "---|" * len(out.columns))
    for _, r in out.iterrows():
        print("| " + " | ".join([str(r["world"]), str(r["trials"])] + [f"{v:.0f}" for v in r.iloc[2:]]) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
