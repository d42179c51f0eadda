"""The report's static figures (matplotlib, Agg backend), each as PNG and SVG under ``OUT/img/``.

* per figure of the text: PD vs NN vs the best classical scheme (vs the floor when issue 15 provides it),
  the median e1 over the seeds and the min-max envelope (the sweeps' ``--record summary`` traces,
  :func:`satexp.runs.report.envelope`);
* a bar chart of each table, with the 95 % intervals;
* the feasibility of each reference (peak needed torque per joint against the limit);
* the gain study: heat maps of the NN/PD ratio of mean RMS error, the feasible region outlined.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .plan import ACT_MODELS, CHAPTERS

COLORS = {"pd": "#1f77b4", "nn": "#d62728", "aw": "#2ca02c", "floor": "#000000"}


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"figure.dpi": 80, "figure.constrained_layout.use": False, "font.size": 9, "axes.grid": True, "grid.alpha": 0.3,
                         "svg.hashsalt": "satexp", "svg.fonttype": "none"})
    return plt


def _save(fig: Any, out: Path, name: str, title: str, caption: str, section: str) -> dict[str, str]:
    img = out / "img"
    img.mkdir(parents=True, exist_ok=True)
    fig.savefig(img / f"{name}.png", dpi=80, metadata={"Software": None})
    fig.savefig(img / f"{name}.svg", metadata={"Date": None, "Creator": None})
    import matplotlib.pyplot as plt

    plt.close(fig)
    return {"name": name, "png": f"img/{name}.png", "svg": f"img/{name}.svg", "title": title,
            "caption": caption, "section": section}


def _envelope(ax: Any, env: dict[str, tuple[np.ndarray, np.ndarray]], key: str, label: str, color: str) -> bool:
    if key not in env:
        return False
    t, e = env[key]
    ax.fill_between(t, e[0], e[2], color=color, alpha=0.2, lw=0)
    ax.plot(t, e[1], color=color, lw=1.0, label=f"{label} (median; band: min-max over seeds)")
    return True


def _bars(ax: Any, labels: list[str], stats: list[dict[str, Any] | None], colors: list[str], metric: str) -> None:
    x = np.arange(len(labels))
    m = np.array([s["mean"] if s else np.nan for s in stats], dtype=float)
    lo = np.array([s["lo"] if s else np.nan for s in stats], dtype=float)
    hi = np.array([s["hi"] if s else np.nan for s in stats], dtype=float)
    err = np.vstack([np.nan_to_num(m - lo), np.nan_to_num(hi - m)])
    ax.bar(x, np.nan_to_num(m), color=colors, yerr=err, capsize=3, ecolor="black", error_kw={"lw": 0.8})
    ax.set_xticks(x)
    ax.set_xticklabels(labels, rotation=60, ha="right", fontsize=7)
    ax.set_title(metric, fontsize=9)
    fin = m[np.isfinite(m) & (m > 0)]
    if fin.size and fin.max() / max(fin.min(), 1e-300) > 50:
        ax.set_yscale("log")


def _short(row: dict[str, Any]) -> str:
    kind = row["kind"]
    if kind in ("pd", "nn"):
        return kind.upper() + " (text)"
    return str(row["case"])


def draw_all(numbers: dict[str, Any], agg: Any, runs_root: Path, out: Path) -> list[dict[str, str]]:
    """Every figure of the report; returns their descriptions (name, png, svg, title, caption, section).

    Parameters
    ----------
    numbers : dict
        The report's numbers (:func:`satexp.report.build.build`).
    agg : satexp.report.build._Agg
        The sweep aggregates (ids of the sweeps whose traces are drawn).
    runs_root : Path
    out : Path
    """
    from ..runs.report import envelope

    plt = _plt()
    plots: list[dict[str, str]] = []
    envs: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]] = {}

    def env_of(sweep: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        if sweep not in envs:
            sid = agg.ids.get(sweep)
            envs[sweep] = envelope(runs_root, sid) if sid else {}
        return envs[sweep]

    chs = {c.claim: c for c in CHAPTERS}
    for cl in numbers["claims"]:
        ch = chs[cl["claim"]]
        sec = f"claim-{cl['claim']}"
        # 1. the figure of the text: PD vs NN vs best classical scheme
        fig, ax = plt.subplots(figsize=(8, 3.6))
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.13, top=0.9)
        _envelope(ax, env_of(sec), f"g000-{ch.pd}", "PD", COLORS["pd"])
        _envelope(ax, env_of(sec), f"g000-{ch.nn}", "NN", COLORS["nn"])
        if cl["best_classical"]:
            _envelope(ax, env_of(f"aw-{cl['claim']}"), f"g000-{cl['best_classical']}",
                      f"best classical: {cl['best_classical']}", COLORS["aw"])
        fl_row = next((r for r in cl["rows"] if r.get("kind") == "floor"), {})
        trace = (fl_row.get("floor") or {}).get("trace")
        if trace:
            ax.plot(trace["t"], trace["e1"], color=COLORS["floor"], lw=0.9, ls="--",
                    label="floor: the optimal input inside the limits (IPOPT)")
            floor_note = "floor: dashed, the least error of any input inside the limits"
        else:
            floor_note = "floor: " + str(fl_row.get("pending") or "not measured")
        ax.set_xlabel("t [s]")
        ax.set_ylabel("e1 [rad]")
        ax.set_title(f"{ch.figures}: e1, PD vs NN vs best classical scheme ({floor_note})", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        plots.append(_save(fig, out, f"{cl['claim'].replace('.', '_')}-envelope", f"{ch.figures}: e1 over the seeds",
                           f"{ch.title}: tracking error e1, median and min-max envelope over "
                           f"{numbers['meta']['n_seeds']} seeds; PD and NN at the text's gains; the best classical "
                           f"scheme (lowest mean RMS e) of the antiwindup experiment at the same horizon; "
                           f"{floor_note}.", sec))
        # 2. the coupled arm and the extra pairs
        pairs = ([("coupled arm (6.45)", *ch.arm)] if ch.arm else []) + list(ch.extra)
        for lab, a, b in pairs:
            fig, ax = plt.subplots(figsize=(8, 3.2))
            fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.9)
            _envelope(ax, env_of(sec), f"g000-{a}", f"PD ({a})", COLORS["pd"])
            _envelope(ax, env_of(sec), f"g000-{b}", f"NN ({b})", COLORS["nn"])
            ax.set_xlabel("t [s]")
            ax.set_ylabel("e1 [rad]")
            ax.set_title(f"{ch.figures}, {lab}: e1, PD vs NN", fontsize=9)
            ax.legend(fontsize=7, loc="upper right")
            slug = lab.split(" ")[0].lower()
            plots.append(_save(fig, out, f"{cl['claim'].replace('.', '_')}-envelope-{slug}",
                               f"{ch.figures}, {lab}", f"{ch.title}, {lab}: e1 median and min-max envelope over the "
                               "seeds.", sec))
        # 3. bar charts of the table, one per reading group
        rows = [r for r in cl["rows"] if r["stats"]]
        groups: dict[str, list[str]] = {}
        for t in cl["tests"]:
            if t["plant"] == "text" and t["metric"] not in groups.setdefault(t["group"], []):
                groups[t["group"]].append(t["metric"])
        for gname, mets in groups.items():
            fig, axs = plt.subplots(1, len(mets), figsize=(max(4.0, 3.2 * len(mets)), 3.8), squeeze=False)
            fig.subplots_adjust(left=0.08, right=0.98, bottom=0.42, top=0.88, wspace=0.35)
            for ax, m in zip(axs[0], mets):
                cols = [COLORS["pd"] if r["kind"].startswith("pd") or r["kind"] == "aw_pd" else
                        COLORS["nn"] if r["kind"].startswith("nn") else COLORS["aw"] for r in rows]
                _bars(ax, [_short(r) for r in rows], [r["stats"].get(m) for r in rows], cols, m)
            fig.suptitle(f"{ch.title}: {gname} (mean, 95 % interval over the seeds)", fontsize=9)
            plots.append(_save(fig, out, f"{cl['claim'].replace('.', '_')}-bars-{gname.replace(' ', '_')}",
                           f"{ch.title}: {gname}", f"The table's {gname} columns as bars (mean and 95 % interval "
                           "of the mean over the seeds).", sec))
        # 4. feasibility
        if cl["feasibility"]:
            fig, ax = plt.subplots(figsize=(4.5, 3.0))
            fig.subplots_adjust(left=0.17, right=0.97, bottom=0.12, top=0.88)
            fs = cl["feasibility"]
            x = np.arange(len(fs))
            ax.bar(x, [f["peak"]["mean"] for f in fs], color="#7f7f7f")
            ax.axhline(fs[0]["tau_max"], color="black", ls="--", lw=1, label="tau_max")
            ax.set_xticks(x)
            ax.set_xticklabels([f"joint {f['joint']}" for f in fs])
            ax.set_ylabel("peak |tau_needed| [N m]")
            ax.set_title(f"{ch.title.split(':')[0]}: torque the reference needs", fontsize=9)
            ax.legend(fontsize=7)
            plots.append(_save(fig, out, f"{cl['claim'].replace('.', '_')}-feasibility",
                           f"{ch.title}: feasibility", "Peak torque the reference needs (the plant's inverse "
                           "dynamics along x_d) per joint against the limit.", sec))
    # 5. actuators
    act = numbers.get("actuators")
    if act:
        for tab in act["tables"]:
            fig, ax = plt.subplots(figsize=(8, 3.6))
            fig.subplots_adjust(left=0.08, right=0.98, bottom=0.28, top=0.9)
            x = np.arange(len(tab["rows"]))
            for k, (who, off) in enumerate((("pd", -0.2), ("nn", 0.2))):
                st = [r[who]["stats"].get("e_rms") for r in tab["rows"]]
                m = np.array([s["mean"] if s else np.nan for s in st])
                err = np.vstack([np.nan_to_num(m - np.array([s["lo"] if s else np.nan for s in st])),
                                 np.nan_to_num(np.array([s["hi"] if s else np.nan for s in st]) - m)])
                ax.bar(x + off, np.nan_to_num(m), 0.4, yerr=err, capsize=3, color=COLORS[who],
                       label=who.upper() + " (the text's gains, unchanged)")
            ax.set_xticks(x)
            ax.set_xticklabels([r["label"] for r in tab["rows"]], rotation=30, ha="right", fontsize=7)
            ax.set_ylabel("RMS e [rad]")
            ax.set_title(f"When does it help? {tab['label']}: RMS e per actuator model", fontsize=9)
            ax.legend(fontsize=7)
            plots.append(_save(fig, out, f"act-{tab['plant']}-bars", f"Actuator models, {tab['label']}",
                           "Mean RMS e and its 95 % interval over the seeds, PD and NN at the text's gains, "
                           "evaluated unchanged on each actuator model (no sensor noise).", "actuators"))
            fig, axs = plt.subplots(2, 4, figsize=(11, 5), sharex=True, squeeze=False)
            fig.subplots_adjust(left=0.06, right=0.98, bottom=0.08, top=0.88, hspace=0.35)
            for ax, (m, mlabel, extra) in zip(axs.flat, ACT_MODELS):
                sweep = f"act-{m}" if extra else "act"
                base = "gain" if extra else m
                _envelope(ax, env_of(sweep), f"g000-{tab['plant']}-{base}_pd", "PD", COLORS["pd"])
                _envelope(ax, env_of(sweep), f"g000-{tab['plant']}-{base}_nn", "NN", COLORS["nn"])
                ax.set_title(mlabel, fontsize=8)
            axs.flat[-1].axis("off")
            axs.flat[0].legend(fontsize=6)
            fig.suptitle(f"{tab['label']}: e1 over the seeds per actuator model (median, min-max band)", fontsize=9)
            plots.append(_save(fig, out, f"act-{tab['plant']}-envelopes", f"Actuator models, {tab['label']}: e1",
                           "e1 median and min-max envelope over the seeds, PD vs NN, per actuator model.",
                           "actuators"))
    # 6. gain study
    for gs in numbers["gain_study"]:
        for axis, ykey in (("lam", "Lambda"), ("S", "S (NN rate)")):
            r = np.asarray(gs[f"ratio_{axis}"], dtype=float)
            feas = np.asarray(gs[f"feasible_{axis}"], dtype=bool)
            fig, ax = plt.subplots(figsize=(5.2, 4.2))
            fig.subplots_adjust(left=0.15, right=0.97, bottom=0.12, top=0.88)
            with np.errstate(all="ignore"):
                lr = np.log10(r)
            vmax = max(0.5, float(np.nanmax(np.abs(lr)))) if np.isfinite(lr).any() else 1.0
            im = ax.imshow(lr.T, origin="lower", cmap="RdBu_r", vmin=-vmax, vmax=vmax, aspect="auto")
            n = len(gs["factors"])
            for i in range(n):
                for j in range(n):
                    v = r[i, j]
                    ax.text(i, j, "div" if not math.isfinite(v) else f"{v:.3g}", ha="center", va="center",
                            fontsize=7, fontweight="bold" if feas[i, j] else "normal")
                    if feas[i, j]:
                        ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, ec="black", lw=1.6))
            ax.set_xticks(range(n))
            ax.set_xticklabels([f"{f:g}x" for f in gs["factors"]])
            ax.set_yticks(range(n))
            ax.set_yticklabels([f"{f:g}x" for f in gs["factors"]])
            ax.set_xlabel("K_v / the text's K_v")
            ax.set_ylabel(f"{ykey} / the text's")
            ax.set_title(f"Sec. {gs['claim']} ({gs['experiment']}): NN/PD mean RMS e\n(boxed: feasible)", fontsize=9)
            fig.colorbar(im, ax=ax, label="log10(NN/PD)")
            plots.append(_save(fig, out, f"gain-{gs['claim'].replace('.', '_')}-{axis}",
                           f"Gain study Sec. {gs['claim']}: K_v x {ykey}",
                           f"NN/PD ratio of the mean RMS e over the gain seeds; blue: the NN helps. Boxed cells "
                           f"are feasible (no run diverged and the PD's command is at a limit at most "
                           f"{numbers['meta']['feasible_sat']:.0%} of the horizon).", "gain"))
    return plots
