"""The pictures: learning curves like the paper's (Figs. 3, 5, 6) and a factored graph like its Figure 2.

    plot_learning_curves(learning_curves(df), "curves.png")     # rllib_factored.results.analysis makes the curves
    draw_graph(env.unwrapped.factored_graph("policy"), "graph.png")

Both return the matplotlib figure, and save a PNG where a path is given.
"""

from __future__ import annotations

import pandas as pd

from rllib_factored.graphs.graph import FactoredGraph, index_span
from rllib_factored.models.nn import DEFAULT_MODE


def plot_learning_curves(curves: pd.DataFrame, path=None, ylabel: str = "episode return"):
    """One panel per experiment (and env config), a mean line and a ±1 std band per variant, like the paper."""
    import matplotlib.pyplot as plt

    if "setting" not in curves:  # a table built by hand: one setting
        curves = curves.assign(setting="-")
    panels = list(curves.groupby(["experiment", "env_config", "setting", "mode", "critic"]))
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.2), squeeze=False)
    for ax, (key, panel) in zip(axes[0], panels):
        for variant, curve in panel.groupby("variant"):
            ax.plot(curve["env_steps"], curve["mean"], label=f"{variant} ({curve['seeds'].iloc[0]} seeds)")
            ax.fill_between(curve["env_steps"], curve["mean"] - curve["std"], curve["mean"] + curve["std"], alpha=0.25)
        experiment, env_config, setting, mode, critic = key
        rest = [env_config] if env_config else []
        rest += [setting] if setting != "-" else []
        rest += [f"mode: {mode}"] if mode != DEFAULT_MODE else []
        rest += [f"critic: {critic}"] if critic != "-" else []
        ax.set_title("\n".join([experiment, *rest]), fontsize=9)
        ax.set_xlabel("env steps")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig


def draw_graph(graph: FactoredGraph, path=None, title: str | None = None, reference: FactoredGraph | None = None):
    """Draws the bipartite graph (inputs left, outputs right, one edge per parent) like the paper's Figure 2.

    With a ``reference`` graph of the same groups (an env's own, beside one discovered from data), the edges
    where the two differ are marked: this graph's alone in orange, the reference's alone dashed red.
    Saves a PNG when ``path`` is given; returns the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    ins, outs = list(graph.inputs), list(graph.outputs)
    rows = max(len(ins), len(outs))
    fig, ax = plt.subplots(figsize=(6.5, 0.9 + 0.38 * rows))
    y_in = {name: rows - 1 - k * (rows - 1) / max(len(ins) - 1, 1) for k, name in enumerate(ins)}
    y_out = {name: rows - 1 - k * (rows - 1) / max(len(outs) - 1, 1) for k, name in enumerate(outs)}
    if reference is not None and (list(reference.inputs) != ins or list(reference.outputs) != outs):
        raise ValueError("draw_graph: the reference graph must have the same input and output groups")
    ours = {(out, name) for out, parents in graph.parents.items() for name in parents}
    theirs = ours if reference is None else {(o, n) for o, parents in reference.parents.items() for n in parents}
    styles = {"both": dict(color="0.6", lw=0.8), "only here": dict(color="tab:orange", lw=1.6),
              "only in the reference": dict(color="tab:red", lw=1.2, ls="--")}
    for kind, edges in (("both", ours & theirs), ("only here", ours - theirs), ("only in the reference", theirs - ours)):
        for k, (out, name) in enumerate(sorted(edges)):
            ax.plot([0, 1], [y_in[name], y_out[out]], zorder=1, label=kind if k == 0 and kind != "both" else None,
                    **styles[kind])
    ax.scatter([0] * len(ins), list(y_in.values()), s=90, color="tab:blue", zorder=2, label="inputs")
    ax.scatter([1] * len(outs), list(y_out.values()), s=90, color="tab:green", zorder=2, label="outputs")
    for name, y in y_in.items():
        ax.annotate(f"{name} {index_span(graph.inputs[name])}", (0, y), xytext=(-8, 0), textcoords="offset points",
                    ha="right", va="center", fontsize=8)
    for name, y in y_out.items():
        ax.annotate(f"{name} {index_span(graph.outputs[name])}", (1, y), xytext=(8, 0), textcoords="offset points",
                    ha="left", va="center", fontsize=8)
    ax.set_xlim(-0.9, 1.9)
    ax.set_ylim(-0.7, rows - 0.3)
    ax.axis("off")
    if ours != theirs:
        ax.legend(loc="lower center", fontsize=7, frameon=False, ncol=2, bbox_to_anchor=(0.5, -0.08))
    ax.set_title(title or f"{graph.n_inputs} inputs -> {graph.n_outputs} outputs", fontsize=10)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        plt.close(fig)
    return fig
