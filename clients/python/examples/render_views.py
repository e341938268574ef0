#!/usr/bin/env python3
"""Renders a session's live volume from several angles with each classifier, and exports it.

usage: PYTHONPATH=build/clients/python python3 clients/python/examples/render_views.py \
           --socket /run/microvol/microvold.sock --session 1 --out views/
"""
import argparse
import os

from microvol_client import Client


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--socket", default="/run/microvol/microvold.sock")
    ap.add_argument("--session", type=int, required=True)
    ap.add_argument("--out", default="views")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    with Client(args.socket, client="render-views") as c:
        print(c.info()["server_version"])
        for classifier in ["density", "levoy", "drebin"]:
            for azimuth in [0, 45, 90]:
                png = c.render(args.session, width=400, height=300, classifier=classifier,
                               azimuth_deg=azimuth, elevation_deg=20)
                name = os.path.join(args.out, f"{classifier}-{azimuth}.png")
                with open(name, "wb") as f:
                    f.write(png)
                print(name)
        print(c.export(args.session, os.path.join(args.out, "volume.ome.tif")))


if __name__ == "__main__":
    main()
