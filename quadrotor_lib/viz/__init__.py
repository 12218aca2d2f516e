"""Figures, animations and report macros of quadrotor trajectories.

One module per job, all sharing the figure style of :mod:`.style`:

========================  =====================================================
:mod:`.style`             palette, text sizes, line styles, axis labels, frozen layout
:mod:`.arrays`            time-major checks of the array arguments
:mod:`.states`            :func:`plot_states_controls`: states and thrusts against time
:mod:`.convergence`       :func:`plot_convergence`: KKT measures, cost, step per SQP iteration
:mod:`.path`              :func:`plot_path`: paths in the plane
:mod:`.solve_times`       :func:`plot_solve_times`: controller solve times against the period
:mod:`.save`              :func:`save_figure`: byte-reproducible PDF/PNG; :func:`figures_dir`: the output folder
:mod:`.body`              :func:`draw_quadrotor`: the body, propellers and thrust arrows
:mod:`.frames`            which states an animation shows (hover phases played faster)
:mod:`.animation`         :func:`animate_robot`: a player of a trajectory, one glyph moved frame to frame
:mod:`.tables`            number formats, Markdown, CSV and booktabs tables (notebooks and benchmarks)
:mod:`.movie`             :func:`save_gif`, :func:`save_mp4`, :func:`save_frames`, :func:`show_animation`, ...
:mod:`.filmstrip`         :func:`filmstrip`: body snapshots coloured by time, for print
:mod:`.display`           :func:`show_figure`: compact palette PNGs in Jupyter; :func:`save_and_show`
:mod:`.macros`            :func:`write_macros`, :func:`format_bound`, ...: the report's macros
:mod:`.studies`           the notebooks' study figures: bounds of a plan, feedback gains, recovery, pushes
========================  =====================================================

Arrays are time-major throughout: states ``(T+1, 6)``, controls ``(T, 2)``.
"""

from .animation import animate_robot
from .arrays import check_time_major, positions
from .body import QuadrotorGlyph, draw_quadrotor
from .convergence import plot_convergence
from .display import figure_png, save_and_show, show_figure
from .filmstrip import filmstrip
from .frames import animation_frames, hover_mask
from .macros import MacroClashError, format_bound, format_fixed, read_macros, write_macros
from .movie import (
    ReportFrames,
    render_frames,
    save_animations,
    save_frames,
    save_gif,
    save_mp4,
    show_animation,
    unpack_frames,
)
from .path import plot_path
from .save import figures_dir, save_figure
from .solve_times import plot_solve_times
from .states import plot_plan, plot_states_controls
from .studies import plot_active_thrusts, plot_altitudes, plot_gains, plot_push_sweep, plot_recovery
from .style import COLORS, OKABE_ITO, STYLE, apply_style, control_label, freeze_layout, state_label, style_context
from .tables import Column, Table, fmt, macro_value, markdown_table, tex_escape, tex_num, tex_tabular, write_csv

__all__ = [
    "OKABE_ITO",
    "COLORS",
    "STYLE",
    "style_context",
    "apply_style",
    "state_label",
    "control_label",
    "freeze_layout",
    "check_time_major",
    "positions",
    "plot_states_controls",
    "plot_plan",
    "plot_convergence",
    "plot_path",
    "plot_solve_times",
    "plot_active_thrusts",
    "plot_altitudes",
    "plot_gains",
    "plot_push_sweep",
    "plot_recovery",
    "figures_dir",
    "save_figure",
    "draw_quadrotor",
    "QuadrotorGlyph",
    "ReportFrames",
    "render_frames",
    "save_animations",
    "Column",
    "Table",
    "fmt",
    "macro_value",
    "markdown_table",
    "tex_escape",
    "tex_num",
    "tex_tabular",
    "write_csv",
    "hover_mask",
    "animation_frames",
    "animate_robot",
    "show_animation",
    "save_gif",
    "save_mp4",
    "save_frames",
    "unpack_frames",
    "filmstrip",
    "figure_png",
    "show_figure",
    "save_and_show",
    "MacroClashError",
    "write_macros",
    "read_macros",
    "format_bound",
    "format_fixed",
]
