"""Draw the README's pictures.

``docs/systems.png``: the spring pendulum and the band cart-pole, drawn with
the same functions as the Gymnasium environments' ``render()``.
``docs/simulate.png``: what the README's first command plots
(``simpilco simulate --system pendulum-spring/k100``).

Run: ``.venv/bin/python docs/make_figures.py``.
"""

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from simpilco.systems import get_system
from simpilco.systems.render import draw_cartpole, draw_pendulum
from simpilco.systems.side_by_side import plot_side_by_side, side_by_side

HERE = Path(__file__).parent


def systems_figure() -> None:
    pendulum = get_system("pendulum-spring/k100")
    cartpole = get_system("cartpole-band/k25")
    fig = Figure(figsize=(10.0, 4.0), dpi=120)
    FigureCanvasAgg(fig)
    ax_p = fig.add_axes((0.0, 0.0, 0.36, 0.9))
    ax_c = fig.add_axes((0.38, 0.05, 0.62, 0.8))
    # Pendulum pressing into the spring; cart pulled back by the band.
    draw_pendulum(ax_p, np.array([0.0, np.pi - 0.2]), pendulum.config)
    draw_cartpole(ax_c, np.array([0.8, 0.0, 0.0, 2.6]), cartpole.config)
    ax_p.set_title("pendulum-spring: spring above the pivot", fontsize=11)
    ax_c.set_title("cartpole-band: elastic band from track centre to cart", fontsize=11)
    ax_p.text(
        0.0,
        -0.35,
        "tip pressing into the spring\n(contact within 0.3 rad of upright)",
        ha="center",
        fontsize=9,
    )
    ax_c.text(0.0, -0.45, "band pulls the cart back with -k x", ha="center", fontsize=9)
    fig.text(
        0.5,
        0.16,
        "green x: target tip position; the simplified models have no spring and no band",
        ha="center",
        fontsize=9,
        color="0.3",
    )
    fig.savefig(HERE / "systems.png", bbox_inches="tight", pad_inches=0.1)
    print(f"wrote {HERE / 'systems.png'}")


def simulate_figure() -> None:
    system = get_system("pendulum-spring/k100")
    plot_side_by_side(side_by_side(system, "swing", seed=0), system, HERE / "simulate.png")
    print(f"wrote {HERE / 'simulate.png'}")


if __name__ == "__main__":
    systems_figure()
    simulate_figure()
