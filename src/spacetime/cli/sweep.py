"""``spacetime sweep``: every variant of a scene solved in parallel (``spacetime.sweep``), with a line per variant."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..errors import SceneError
from .common import EXIT_NOT_OPTIMAL, EXIT_SCENE, app, err, out


@app.command()
def sweep(
    scene: Path = typer.Argument(..., help="Scene file (TOML)."),
    vary: list[str] = typer.Option(..., "--vary", "-v", help="KEY=VALUES, repeatable: lo:hi:n, a,b,c or a JSON "
                                   "array; KEY like time.duration or constraint[NAME].value[0]."),
    out_dir: Path = typer.Option(Path("out/sweep"), "--out", "-o", help="Folder for NNNN/ per variant, sweep.json, sweep.csv."),
    workers: Optional[int] = typer.Option(None, help="Parallel solves (default: the machine's cores)."),
    backend: str = typer.Option("process", help="process (local pool), ray (the sweep extra; RAY_ADDRESS or a local Ray) or serial."),
    warm: bool = typer.Option(True, "--warm/--cold", help="Start each variant from its neighbour's optimum."),
    plots: bool = typer.Option(False, "--plots/--no-plots", help="Also write plot.svg per variant."),
    resume: bool = typer.Option(False, "--resume", help="Keep the variants OUT/sweep.json already lists as optimal."),
    repair: bool = typer.Option(True, "--repair/--no-repair", help="Once every chain is done, re-solve each chain's "
                                "first variant from the chain before it, and on while that lands lower."),
    audit: bool = typer.Option(True, "--audit/--no-audit", help="Once the chains are done, re-solve the variants whose "
                               "cost is out of line with their neighbours' (from the neighbours and from scratch) "
                               "and a sample from scratch; keep the best."),
    cold_check: Optional[float] = typer.Option(None, "--cold-check", help="The audit solves at least this fraction "
                                               "of the variants from scratch too (default sweep.COLD_CHECK, 1/8; "
                                               "1: every one, the strict guarantee)."),
    quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress display."),
) -> None:
    """Solve every variant of a scene (the product of the --vary values), in parallel.

    Every variant is checked before anything is solved. Exit codes: 0 every variant optimal, 2 bad scene or
    --vary, 3 some variant not optimal (its best iterate and report are still written).
    """
    from rich.markup import escape

    from .. import sweep as sw

    try:
        table = dict(sw.parse_vary(v) for v in vary)
        total = 1
        for v in table.values():
            total *= len(v)

        def show(row, done, n):
            if not quiet:
                tag = "ok" if row.get("ok") else row.get("status", "?")
                cost = f"{row['cost']:.6g}" if "cost" in row else row.get("error", "")
                warm_tag = ", kept from the earlier run" if row.get("resumed") else \
                    f", {row.get('start', 'repaired')}, was {row['cost_before']:.6g}" if row.get("repaired") and row.get("cost_before") is not None else \
                    f", {row.get('start', 'repaired')}" if row.get("repaired") else \
                    f", {row.get('start', 'warm')}" if row.get("warm") and not row.get("retried_cold") else ""
                err.print(escape(f"[{done}/{n}] variant {row['index']}: {tag} {cost} ({row['wall_s']:.2f} s{warm_tag})"),
                          highlight=False)

        res = sw.run(scene, table, out_dir, workers=workers, backend=backend, warm=warm, plots=plots,
                     resume=resume, repair=repair, audit=audit, progress=show,
                     **({} if cold_check is None else {"cold_check": cold_check}))
    except SceneError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", highlight=False)
        raise typer.Exit(EXIT_SCENE) from None
    n_ok = sum(bool(r.get("ok")) for r in res.rows)
    out.print(f"{n_ok} of {len(res.rows)} variants optimal in {res.wall_s:.1f} s; wrote {res.out / 'sweep.json'}, "
              f"sweep.csv and {len(res.rows)} folders", highlight=False, markup=False)
    if n_ok < len(res.rows):
        raise typer.Exit(EXIT_NOT_OPTIMAL)


