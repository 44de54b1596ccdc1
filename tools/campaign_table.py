"""The campaign table of a ``campaign.csv`` (``trocar compare --seeds``): what ``campaign.md``
holds, per-plant rows included, rebuilt from the one-line-per-run file the results keep.

    .venv/bin/python tools/campaign_table.py docs/results/campaign/recommended/campaign.csv

A run that did not finish counts as worse than any number, as in the campaign itself.
"""

from __future__ import annotations

import argparse
import sys

from trocar.report.campaign import read_csv, render_campaign, summarise_campaign


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("csv", help="a campaign.csv")
    a = p.parse_args(argv)
    print(render_campaign(summarise_campaign(read_csv(a.csv)), f"# {a.csv}"), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
