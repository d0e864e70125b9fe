"""`bench objects`: the object catalogue as a table."""

from __future__ import annotations

import argparse

from benchmark.cli.flags import Subparsers, add_data_flags


def add_objects(sub: Subparsers) -> None:
    objects = sub.add_parser("objects", help="list the object catalogue")
    add_data_flags(objects)
    objects.set_defaults(func=_cmd_objects)


def _cmd_objects(args: argparse.Namespace) -> int:
    from assets.ycb.catalog import load_catalog

    catalog = load_catalog(args.ycb_root, args.objects_dir)
    rows = [("id", "name", "aliases", "kind", "mass_kg", "mass_from", "friction", "benchmark")]
    for spec in catalog.objects:
        overridden = spec.kind != "user" and spec.user_table is not None
        rows.append(
            (
                spec.id,
                spec.name,
                ",".join(spec.aliases),
                spec.kind + ("+user" if overridden else ""),
                f"{spec.mass_kg:.4g}",
                spec.mass_source,
                f"{spec.friction[0]:g}",
                "yes" if spec.in_benchmark else "",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        cells = (cell.ljust(width) for cell, width in zip(row, widths, strict=True))
        print("  ".join(cells).rstrip())
    table = f" and {catalog.user_table}" if catalog.user_table else ""
    print(f"\n{len(catalog.objects)} objects from {catalog.root}{table}")
    print(
        "mass_from: ycb = YCB object table (Calli et al. 2015), density = mesh volume x material "
        "density (give the real mass in an objects.csv: --objects-dir), proxy = "
        "assets/ycb/proxies.py, user = your objects.csv (kind ycb+user: it sets mass or friction)"
    )
    return 0
