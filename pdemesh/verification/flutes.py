"""Fluted cups: the container study's cup with radial harmonics on its derivative rings, for
the circumferential mesh-resolution rule (``pdemesh.geometry.ELEMENTS_PER_WAVE``).

One job: the outputs of the cup of ``studies/container.toml`` at its start design plus the
radial harmonic ``waves`` (amplitude ``amplitude`` m, cos) on each ring of ``rings``, on a
lattice of ``columns`` columns (the study's graded rows, or ``rows`` uniform ones), elastic,
with the lowest buckling factors. docs/theory.md, "Meshing fluted walls", quotes what
:func:`convergence` measures.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["STUDY", "convergence", "fluted_config", "fluted_outputs"]

STUDY = Path(__file__).resolve().parents[2] / "studies" / "container.toml"
RINGS = ("d0", "c0", "d1", "c1")


def fluted_config(waves: int, amplitude: float, *, rows: int | None = 40,
                  columns: int | None = None, rings=RINGS, samples: int | None = None,
                  a: float | None = None):
    """The container configuration of the fluted cup (harmonic variables cos.``waves`` on
    ``rings`` at ``amplitude`` m, bounds +-2 ``amplitude``), on a uniform lattice of rows x
    columns (columns None: the wave rule's own count), or with ``rows=None`` on the study's
    graded lattice with ``columns`` interior columns (rows to match). ``samples``, ``a``:
    override the [surface] keys (a small ``a`` carries the flutes along the wall)."""
    from pdemesh.container.config import parse
    from pdemesh.studyfile import read_study_file

    raw = dict(read_study_file(STUDY).model_sections)
    if rows is None:  # the study's graded mesh, ``columns`` its interior count
        raw["mesh"] = {**raw["mesh"], **({"columns": columns} if columns else {})}
    else:
        raw["mesh"] = {"layout": "lattice", "rows": rows, "n_triangles": 4000,
                       **({"columns": columns} if columns else {})}
    for key, val in (("samples", samples), ("a", a)):
        if val is not None:
            raw["surface"] = {**raw["surface"], key: val}
    raw["model"] = {k: v for k, v in raw["model"].items() if k != "rim_bead"}
    raw["model"]["analysis"] = "elastic"
    span = 2 * abs(amplitude) or 1e-3
    raw["variables"] = [v for v in raw["variables"] if v["name"] != "rim_bead.thickness"] + [
        {"name": f"{r}.cos.{waves}", "lower": -span, "upper": span, "start": amplitude}
        for r in rings]
    return parse(raw, str(STUDY))


def fluted_outputs(waves: int, amplitude: float, columns: int, *, rows: int | None = 40,
                   a: float | None = None) -> dict:
    """{buckling_factor, stress, max_displacement, n_triangles} of the fluted cup."""
    from pdemesh.container.model import ContainerModel

    cfg = fluted_config(waves, amplitude, rows=rows, columns=columns, a=a)
    model = ContainerModel(cfg.with_mesh(waves=0))  # any columns: the rule is what is measured
    info = model.outputs(model.x0)
    return {k: info[k] for k in ("buckling_factor", "stress", "max_displacement",
                                 "n_triangles", "min_alpha")}


def convergence(waves: int = 12, amplitude: float = 1e-3, per_wave=(4, 6, 8, 12, 16, 24), *,
                rows: int | None = None, a: float | None = None) -> list[dict]:
    """Outputs against elements per wave (columns = per_wave x waves; rows fixed, or with
    ``rows=None`` the study's graded lattice, rows near-equilateral to the columns), each
    with its relative deviation from the finest ("dev_" keys)."""
    out = [{"per_wave": e, **fluted_outputs(waves, amplitude, int(e * waves), rows=rows, a=a)}
           for e in per_wave]
    ref = out[-1]
    for row in out:
        for key in ("buckling_factor", "stress", "max_displacement"):
            row["dev_" + key] = float(row[key] / ref[key] - 1.0)
    return out


if __name__ == "__main__":  # python -m pdemesh.verification.flutes [waves] [amplitude]
    import sys

    k = int(sys.argv[1]) if len(sys.argv) > 1 else 12
    a = float(sys.argv[2]) if len(sys.argv) > 2 else 1e-3
    n_rows = int(sys.argv[3]) if len(sys.argv) > 3 and sys.argv[3] != "graded" else None
    per = tuple(float(e) for e in sys.argv[4].split(",")) if len(sys.argv) > 4 else (
        4, 6, 8, 12, 16, 24)
    smoothing = float(sys.argv[5]) if len(sys.argv) > 5 else None
    for row in convergence(k, a, per, rows=n_rows, a=smoothing):
        print(" ".join(f"{key}={val:.6g}" if isinstance(val, float) else f"{key}={val}"
                       for key, val in row.items()), flush=True)
