"""Reproduce the paper's Figs. 3–6 and its ISEC-against-L claim with :class:`ObserverPI` on Alkylation-v1.

``python -m baselines.reproduce --out docs/figures`` writes ``fig3_bode.png``,
``fig4_eta0_L0.5.png``, ``fig5_eta0_L5.png``, ``fig6_effect_of_L.png``, ``sampled_radius.png`` and
``isec_table.md`` (ISEC against L and η̂(0) at dt = 1 s and 10 s). REPRODUCTION.md discusses them.

Every run starts at the nominal steady state that holds 283 K (the paper gives no initial
condition), with the nominal plant, the setpoint 283 K and Kc = −0.02 1/s; only L and the
initial estimate η̂(0) [K/s] vary. The nominal heat generation is η ≈ 0.093 K/s.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import cast

import matplotlib
import matplotlib.pyplot as plt
import numpy as np

from alkyl_gym.env import AlkylationVectorEnv, EnvConfig
from alkyl_gym.physics.operating import SETPOINT
from alkyl_gym.physics.params import DEFAULT_PARAMS
from alkyl_gym.scenarios.distributions import Fixed
from alkyl_gym.scenarios.spec import Scenario
from baselines import analysis as an
from baselines.controllers import ObserverPI, nominal_heat_generation

KC = -0.02  # [1/s]
L_GRID = (0.1, 0.2, 0.5, 1.0, 2.0, 5.0)  # [1/s]
ETA0_PAPER = (0.0, 1.0, 5.0, 10.0)  # [K/s] the paper's η̂(0)
EPISODE = 3600.0  # [s]
DPI = 100

#: The paper gives no initial condition: start at the nominal steady state holding 283 K.
PAPER_SCENARIO = Scenario(
    name="paper",
    description="nominal plant at the 283 K steady state",
    initial_temperature=Fixed(SETPOINT),
)


def run_grid(
    dt: float,
    settings: Sequence[tuple[float, float, bool]],
    episode_length: float = EPISODE,
) -> dict[str, np.ndarray]:
    """Run one episode per ``(L, eta_hat0, anti_windup)`` in one vector env at interval ``dt``.

    Returns arrays (n_settings, n_steps + 1) from t = 0: ``time``, ``T`` (true temperature),
    ``u`` (coolant applied over the interval that starts there), ``eta_hat``; and per setting
    the totals ``ise``, ``isc``, ``isec`` [K² s] and ``terminated``.
    """
    cfg = EnvConfig(dt=dt, episode_length=episode_length)
    n = len(settings)
    env = AlkylationVectorEnv(num_envs=n, scenario=PAPER_SCENARIO, config=cfg)
    policies = [ObserverPI(env, Kc=KC, L=L, eta_hat0=e, anti_windup=w) for L, e, w in settings]
    obs, info = env.reset(seed=0)
    ns = cfg.n_steps
    T = np.empty((n, ns + 1))
    u = np.full((n, ns + 1), np.nan)
    eta_hat = np.full((n, ns + 1), np.nan)
    T[:, 0] = info["temperature"]
    totals = {k: np.zeros(n) for k in ("ise", "isc", "penalty")}
    terminated = np.zeros(n, dtype=bool)
    states: list[np.ndarray | None] = [None] * n
    for k in range(ns):
        actions = np.empty((n, 1), dtype=np.float32)
        for i, pol in enumerate(policies):
            a, states[i] = pol.predict(obs[i : i + 1], states[i], np.array([k == 0]))
            actions[i] = a[0]
            eta_hat[i, k] = ObserverPI.eta_hat(cast(np.ndarray, states[i]))[0]
        obs, _, term, trunc, info = env.step(actions)
        T[:, k + 1] = info["temperature"]
        u[:, k] = info["coolant"]
        for key in totals:
            totals[key] += np.where(terminated, 0.0, info[key])
        terminated |= term
        if trunc.any() and k < ns - 1:
            raise RuntimeError(f"episode truncated early at step {k}: {info.get('failure')}")
    return {
        "time": dt * np.arange(ns + 1),
        "T": T,
        "u": u,
        "eta_hat": eta_hat,
        "ise": totals["ise"],
        "isc": totals["isc"],
        "isec": totals["ise"] + totals["isc"] + totals["penalty"],
        "terminated": terminated,
    }


# --- figures -------------------------------------------------------------------------------
def fig3_bode(path: Path) -> None:
    """Bode plot of the derived G_E (y → η̂) and G_d (T_in → η̂, u independent), and Eq. 8."""
    w = np.logspace(-4, 2, 400)
    sets = ((KC, 0.5), (KC, 5.0), (-0.05, 0.5))
    fig, (ax_m, ax_p) = plt.subplots(2, 1, figsize=(7.5, 6.5), sharex=True)
    colors = ("C0", "C1", "C2")
    for (kc, L), c in zip(sets, colors):
        ge = an.freq(an.estimator_tf(kc, L), w)
        gd = an.freq(an.disturbance_tf(L), w)
        lab = f"Kc={kc:g}, L={L:g}"
        ax_m.loglog(w, np.abs(ge), c, label=f"$G_E$ {lab}")
        ax_m.loglog(w, np.abs(gd), c, ls="--", label=f"$G_d$ {lab}")
        ax_p.semilogx(w, np.degrees(np.angle(ge)), c)
        ax_p.semilogx(w, np.degrees(np.angle(gd)), c, ls="--")
    e8 = an.paper_eq8(KC, 0.5)
    g8 = an.freq(e8.G_E, w)
    ax_m.loglog(
        w, np.abs(g8), "k:", label=f"Eq. 8 $G_E$ as printed, L=0.5 ($τ_E$={e8.tau_E:.2f} s)"
    )
    ax_p.semilogx(w, np.degrees(np.unwrap(np.angle(g8))), "k:")
    ax_m.set_ylabel("|G| [(K/s)/K]")
    ax_m.set_title(
        "Fig. 3 (derived): estimator η̂ from y ($G_E$, loop closed by Eq. 7)\n"
        "and from $T_{in}$ ($G_d$, applied coolant as input; ≡ 0 in the loop)",
        fontsize=10,
    )
    ax_m.legend(fontsize=7, ncol=2)
    ax_m.grid(True, which="both", alpha=0.3)
    ax_p.set_ylabel("phase [deg]")
    ax_p.set_xlabel("ω [rad/s]")
    ax_p.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_eta0(runs: dict[str, np.ndarray], rows: dict[float, int], L: float, path: Path) -> None:
    """T and u against time for each η̂(0) at one L (Figs. 4, 5)."""
    fig, (ax_t, ax_u) = plt.subplots(2, 1, figsize=(7.5, 6), sharex=True)
    styles = {0.0: "--", 1.0: "-.", 5.0: "-", 10.0: ":"}
    t = runs["time"]
    for e0, i in rows.items():
        ls = styles.get(e0, "-")
        lab = f"η̂(0) = {e0:g} K/s" if e0 in styles else f"η̂(0) = η nominal ({e0:.3f} K/s)"
        col = None if e0 in styles else "0.6"
        ax_t.plot(t, runs["T"][i], ls=ls, color=col, label=lab)
        ax_u.plot(t, runs["u"][i], ls=ls, color=col)
    ax_t.axhline(SETPOINT, color="k", lw=0.5)
    ax_t.set_ylabel("reactor T [K]")
    ax_t.set_title(f"L = {L:g} 1/s, Kc = {KC} 1/s, dt = {runs['time'][1]:g} s", fontsize=10)
    ax_t.legend(fontsize=8)
    ax_u.axhline(DEFAULT_CONFIG.u_low, color="k", lw=0.5)
    ax_u.axhline(DEFAULT_CONFIG.u_high, color="k", lw=0.5)
    ax_u.set_ylabel("coolant u applied [K]")
    ax_u.set_xlabel("time [s]")
    ax_u.set_xlim(0, 300)
    for ax in (ax_t, ax_u):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig6(fine: dict, fine_rows: dict, coarse: dict, coarse_rows: dict, path: Path) -> None:
    """Coolant for L ∈ {0.5, 1, 5} (η̂(0) = 0) at dt = 1 s and at dt = 10 s."""
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.5, 6))
    for L, i in fine_rows.items():
        ax1.plot(fine["time"], fine["u"][i], label=f"L = {L:g}")
    for L, i in coarse_rows.items():
        ax2.plot(coarse["time"], coarse["u"][i], label=f"L = {L:g}")
    ax1.set_xlim(0, 150)
    ax1.set_title("Fig. 6: coolant applied, η̂(0) = 0, dt = 1 s", fontsize=10)
    ax2.set_title("the same at the env's dt = 10 s", fontsize=10)
    for ax in (ax1, ax2):
        ax.axhline(DEFAULT_CONFIG.u_low, color="k", lw=0.5)
        ax.axhline(DEFAULT_CONFIG.u_high, color="k", lw=0.5)
        ax.set_ylabel("u [K]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax2.set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def fig_radius(path: Path) -> None:
    """Spectral radius of the linearised sampled loop against L for dt = 1 s and 10 s."""
    Ls = np.logspace(-2, 1.3, 120)
    fig, ax = plt.subplots(figsize=(7, 4))
    for dt in (10.0, 1.0):
        rho = [an.spectral_radius(KC, L, dt) for L in Ls]
        ax.semilogx(Ls, rho, label=f"dt = {dt:g} s")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("L [1/s]")
    ax.set_ylabel("spectral radius of the sampled loop")
    ax.set_title(f"ObserverPI, Kc = {KC} 1/s, linear plant (η constant)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)


DEFAULT_CONFIG = EnvConfig()


def _settings(eta_nom: float) -> list[tuple[float, float, bool]]:
    s = [(L, e, True) for L in L_GRID for e in (*ETA0_PAPER, eta_nom)]
    s.append((0.5, 10.0, False))  # the naive observer fed the requested coolant: windup check
    return s


def isec_table(runs_by_dt: dict[float, dict], settings: list, eta_nom: float) -> str:
    """Markdown tables of ISEC [K² s] (and ISE) against L and η̂(0), one per dt."""
    cols = (*ETA0_PAPER, eta_nom)
    head = "| L [1/s] | " + " | ".join(
        f"η̂(0)={e:g}" if e in ETA0_PAPER else "η̂(0)=η_nom" for e in cols
    )
    lines = []
    for dt, runs in runs_by_dt.items():
        index = {s: i for i, s in enumerate(settings)}
        for key, what in (("isec", "ISEC = ISE + ISC"), ("ise", "ISE")):
            lines += [
                f"\n{what} [K² s] over {EPISODE:g} s, dt = {dt:g} s, Kc = {KC}:\n",
                head + " |",
            ]
            lines.append("|---" * (len(cols) + 1) + "|")
            for L in L_GRID:
                vals = [runs[key][index[(L, e, True)]] for e in cols]
                flag = ["*" if runs["terminated"][index[(L, e, True)]] else "" for e in cols]
                cells = " | ".join(f"{v:.4g}{f}" for v, f in zip(vals, flag))
                lines.append(f"| {L:g} | {cells} |")
        i = index[(0.5, 10.0, False)]
        j = index[(0.5, 10.0, True)]
        lines.append(
            f"\nWindup check, dt = {dt:g} s, L = 0.5, η̂(0) = 10: ISEC {runs['isec'][j]:.4g} with the "
            f"applied coolant fed to the observer, {runs['isec'][i]:.4g} with the requested one."
        )
    lines.append("\n`*`: left the safe band (terminated, penalty included).")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figures"))
    args = parser.parse_args(argv)
    matplotlib.use("Agg")  # files only; set when the script runs, not when it is imported
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    eta_nom = nominal_heat_generation(DEFAULT_PARAMS)
    settings = _settings(eta_nom)

    fig3_bode(out / "fig3_bode.png")
    fig_radius(out / "sampled_radius.png")
    runs = {dt: run_grid(dt, settings) for dt in (1.0, 10.0)}
    index = {s: i for i, s in enumerate(settings)}
    for L, name in ((0.5, "fig4_eta0_L0.5.png"), (5.0, "fig5_eta0_L5.png")):
        rows = {e: index[(L, e, True)] for e in (*ETA0_PAPER, eta_nom)}
        fig_eta0(runs[1.0], rows, L, out / name)
    fine_rows = {L: index[(L, 0.0, True)] for L in (0.5, 1.0, 5.0)}
    fig6(runs[1.0], fine_rows, runs[10.0], fine_rows, out / "fig6_effect_of_L.png")
    table = isec_table(runs, settings, eta_nom)
    (out / "isec_table.md").write_text(table)
    print(table)
    for dt in (10.0, 1.0):
        rho = ", ".join(f"L={L:g}: {an.spectral_radius(KC, L, dt):.6f}" for L in L_GRID)
        print(f"spectral radius, dt = {dt:g} s: {rho}")


if __name__ == "__main__":
    main()
