"""The campaign table of a ``campaign.csv`` (``trocar compare --seeds``): what ``campaign.md``
holds, per-plant rows included, rebuilt from the one-line-per-run file the results keep.

    .venv/bin/python tools/campaign_table.py docs/results/campaign/recommended/campaign.csv

A run that did not finish counts as worse than any number, as in the campaign itself.
"""

from __future__ import annotations

import argparse
import csv
import sys

from trocar.report.campaign import render_campaign, summarise_campaign


def rows_of(path: str) -> list[dict]:
    """The rows of ``campaign.csv`` in the form ``summarise_campaign`` reads."""
    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            ok = r["status"] == "ok"
            metrics = (
                {
                    "tracking_error_max_m": float(r["tracking_error_max_m"]),
                    "trocar_distance_max_m": float(r["trocar_distance_max_m"]),
                }
                if ok
                else None
            )
            out.append(
                {"law": r["law"], "group": r["group"], "plant": r["plant"], "status": r["status"],
                 "metrics": metrics}
            )  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv", help="a campaign.csv")
    a = p.parse_args(argv)
    print(render_campaign(summarise_campaign(rows_of(a.csv)), f"# {a.csv}"), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
