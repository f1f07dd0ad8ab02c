"""``antibacklash stiffness``: mesh stiffness over a mesh cycle (the paper's Fig. 2).

Shows the stiffness the twin uses (the configured model) for the pinion-pinion
and rack-pinion meshes, and beside it what the tooth geometry predicts
(potential-energy method, with its single/double contact zones) and the
ISO 6336-1 mean c_gamma. ``--model fe`` first solves the plane-strain finite
elements of both meshes (progress on stderr), checks them against a mesh with
flank elements half as large, writes the cache tables the ``fe`` model reads
(``stiffness.*.table_file``, by default ``fe_<mesh>.csv`` here) and shows them.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from antibacklash_ros.cli.common import add_config_options, atomic_output, config_from_args, output_file, plot_file

if TYPE_CHECKING:
    import argparse

    from antibacklash_ros.config import Config
    from antibacklash_ros.model.geometry import Iso6336Stiffness, MeshStiffnessCycle

KINDS = ('pinion_pinion', 'rack_pinion')
PAPER_MEANS = {'pinion_pinion': 4.48e8, 'rack_pinion': 5.68e8}  # [N/m] implied by Eq. 9 (MODEL.md)


@dataclass(frozen=True)
class GeometryReport:
    """What the gear data predict for one kind of mesh.

    Attributes:
        cycle: Potential-energy mesh stiffness over a cycle.
        iso: ISO 6336-1 method B stiffness.
    """

    cycle: MeshStiffnessCycle
    iso: Iso6336Stiffness


def geometry_reports(config: Config) -> dict[str, GeometryReport]:
    """Potential-energy and ISO stiffness of both kinds of mesh from the gear data."""
    from antibacklash_ros.model.geometry import iso6336_stiffness
    from antibacklash_ros.model.geometry_adapter import mesh_cycles, rack_geometry, spur_gear

    gear = spur_gear(config.pinion)
    pp, rp = mesh_cycles(config)
    iso_pp = iso6336_stiffness(gear, gear)
    iso_rp = iso6336_stiffness(gear, rack_geometry(config.pinion, config.rack))
    return {'pinion_pinion': GeometryReport(pp, iso_pp), 'rack_pinion': GeometryReport(rp, iso_rp)}


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Register the subcommand."""
    parser = sub.add_parser('stiffness', help='mesh stiffness over a mesh cycle: CSV, table and plot (Fig. 2)',
                            description=__doc__.splitlines()[0])
    add_config_options(parser)
    parser.add_argument('--cycles', type=int, default=2, help='mesh cycles to write and plot (default 2)')
    parser.add_argument('--samples', type=int, default=360, help='samples per cycle in the CSV (default 360)')
    parser.add_argument('--out', type=output_file, metavar='FILE.csv',
                        help='CSV: roll_angle [rad], fraction, stiffness [N/m]')
    parser.add_argument('--plot', type=plot_file, metavar='FILE.png', help='plot stiffness against roll angle')
    parser.add_argument('--no-geometry', action='store_true', help='skip the geometry and ISO estimates')
    parser.add_argument('--model', choices=('constant', 'wave', 'table', 'geometry', 'fe'),
                        help='stiffness model of both meshes; fe solves the finite elements and caches them')
    parser.set_defaults(func=run)


@dataclass(frozen=True)
class FeReport:
    """Finite-element stiffness of one kind of mesh and its mesh-convergence check.

    Attributes:
        cycle: The FE mesh cycle (``fe_element_size``).
        refined: The same on flank elements half as large.
        path: The cache table written.
    """

    cycle: object
    refined: object
    path: Path

    @property
    def change(self) -> float:
        """Largest relative change of mean, minimum and maximum on refinement [-]."""
        a, b = self.cycle, self.refined
        return max(abs(b.mean / a.mean - 1), abs(b.minimum / a.minimum - 1), abs(b.maximum / a.maximum - 1))


def solve_fe(config: Config, args: argparse.Namespace) -> dict[str, FeReport]:
    """Solve both meshes by finite elements, check convergence, write the cache tables."""
    from antibacklash_ros.cli.common import Progress
    from antibacklash_ros.model.geometry.fe_table import write_table
    from antibacklash_ros.model.geometry_adapter import fe_cycle, fe_table_inputs

    progress = Progress('finite elements', delay=0.0)
    reports = {}
    try:
        for i, kind in enumerate(KINDS):
            runs = []
            for j, refine in enumerate((1.0, 0.5)):
                base = (2 * i + j) / 4
                runs.append(fe_cycle(config, kind, refine, lambda f, b=base: progress(b + f / 4)))
            mesh = getattr(config.stiffness, kind)
            path = Path(mesh.table_file or f'fe_{kind}.csv')
            cycle, fine = runs
            notes = [f'mean {cycle.mean:.6g} N/m, min {cycle.minimum:.6g}, max {cycle.maximum:.6g}, '
                     f'contact ratio {cycle.contact_ratio:.4f}, load {cycle.load:g} N',
                     f'elements {cycle.body_a.elements} + {cycle.body_b.elements}; flank elements halved: mean '
                     f'{fine.mean:.6g} N/m ({100 * (fine.mean / cycle.mean - 1):+.3f} %)']
            reports[kind] = FeReport(cycle, fine, write_table(path, cycle.fraction, cycle.stiffness,
                                                              fe_table_inputs(config, kind), notes))
    finally:
        progress.done()
    return reports


def run(args: argparse.Namespace) -> int:
    """Run the subcommand."""
    from antibacklash_ros.config import replace_fields
    from antibacklash_ros.model.mechanism import Mechanism

    if args.cycles < 1 or args.samples < 4:
        raise ValueError('--cycles must be >= 1 and --samples >= 4')
    config = config_from_args(args)
    fe: dict[str, FeReport] = {}
    model = getattr(args, 'model', None)
    if model:
        extra = {f'stiffness.{kind}.model': model for kind in KINDS}
        if model == 'fe':
            fe = solve_fe(config, args)
            extra.update({f'stiffness.{kind}.table_file': str(r.path.resolve()) for kind, r in fe.items()})
        config = config_from_args(args, extra)
    with warnings.catch_warnings(record=not args.no_geometry) as caught:
        # With the geometry shown, its warnings (undercut, interference) become notes under the
        # table, once each; without it they are the command line's one-line warnings.
        if caught is not None:
            warnings.simplefilter('always')
        # the mesh kinds' stiffness, whichever mechanism.kind uses them
        mech = Mechanism.from_config(replace_fields(config, {'mechanism.kind': 'three_pinion'}))
        geometry = {} if args.no_geometry else geometry_reports(config)
    notes = dict.fromkeys(str(w.message) for w in caught or ())
    fraction = np.arange(args.cycles * args.samples + 1) / args.samples
    roll = fraction * 2 * math.pi / config.pinion.teeth
    curves = {kind: mech.splines[2 * i](fraction + mech.phases[2 * i]) for i, kind in enumerate(KINDS)}

    print(f'{"mesh":14s} {"source":22s} {"mean [N/m]":>11s} {"min [N/m]":>11s} {"max [N/m]":>11s} {"eps":>6s}')
    for kind in KINDS:
        mesh = getattr(config.stiffness, kind)
        k = curves[kind]
        eps = f'{mesh.contact_ratio:6.3f}' if mesh.model == 'wave' else '     -'
        print(f'{kind:14s} {"model: " + mesh.model:22s} {mech.mean_stiffness[2 * KINDS.index(kind)]:11.4g} '
              f'{k.min():11.4g} {k.max():11.4g} {eps}')
        if kind in geometry:
            g = geometry[kind]
            print(f'{"":14s} {"geometry (pot. energy)":22s} {g.cycle.mean:11.4g} {g.cycle.minimum:11.4g} '
                  f'{g.cycle.maximum:11.4g} {g.cycle.contact_ratio:6.3f}')
            print(f'{"":14s} {"ISO 6336-1 c_gamma":22s} {g.iso.c_gamma:11.4g} {"":11s} {"":11s} '
                  f'{g.iso.contact_ratio:6.3f}')
        if kind in fe:
            c, f = fe[kind].cycle, fe[kind].refined
            for label, cyc in (('FE (plane strain)', c), ('FE, flank mesh h/2', f)):
                print(f'{"":14s} {label:22s} {cyc.mean:11.4g} {cyc.minimum:11.4g} {cyc.maximum:11.4g} '
                      f'{cyc.contact_ratio:6.3f}')
        print(f'{"":14s} {"paper, Eq. 9 (implied)":22s} {PAPER_MEANS[kind]:11.4g}')
    for kind, r in fe.items():
        print(f'mesh convergence {kind}: flank elements {r.cycle.settings.element_size * config.pinion.module * 1e3:.3g}'
              f' -> {r.refined.settings.element_size * config.pinion.module * 1e3:.3g} mm change mean/min/max by at '
              f'most {100 * r.change:.2f} % ({"converged" if r.change < 0.01 else "NOT converged"} to 1 %); '
              f'cache {r.path}')
    for note in notes:
        print(f'note: {note}')

    if args.out:
        columns = {'roll_angle': roll, 'fraction': fraction,
                   **{f'k_{kind}': curves[kind] for kind in KINDS}}
        for kind, g in geometry.items():
            columns[f'k_{kind}_geometry'] = g.cycle.stiffness_at(fraction % 1.0)
        for kind, r in fe.items():
            columns[f'k_{kind}_fe'] = r.cycle.stiffness_at(fraction % 1.0)
        path = Path(args.out)
        with atomic_output(path) as tmp:
            np.savetxt(tmp, np.column_stack(list(columns.values())), delimiter=',',
                       header=','.join(columns), comments='', fmt='%.10g')
        print(f'wrote {path}')
    if args.plot:
        _plot(args.plot, config, roll, curves, geometry, args.cycles, fe)
        print(f'wrote {args.plot}')
    return 0


def _plot(path: str, config: Config, roll: np.ndarray, model: dict[str, np.ndarray],
          geometry: dict[str, GeometryReport], cycles: int, fe: dict[str, FeReport]) -> None:
    from antibacklash_ros.cli.plots import figure, save
    from antibacklash_ros.model.geometry import plot_mesh_cycle

    fig, axes = figure(2, 1, (12.0, 7.0))
    titles = {'pinion_pinion': 'pinion-pinion meshes 12, 13', 'rack_pinion': 'rack-pinion meshes 24, 34'}
    for ax, kind in zip(axes[:, 0], KINDS):
        mesh = getattr(config.stiffness, kind)
        ax.plot(np.degrees(roll), model[kind], color='k', lw=1.5, label=f'twin model ({mesh.model})')
        if kind in geometry:
            g = geometry[kind]
            plot_mesh_cycle(ax, g.cycle, label=f'geometry, eps = {g.cycle.contact_ratio:.3f} '
                            '(shaded: two pairs)', cycles=cycles)
            ax.axhline(g.iso.c_gamma, color='tab:red', ls='--', lw=1, label='ISO 6336-1 $c_\\gamma$')
        if kind in fe:
            plot_mesh_cycle(ax, fe[kind].cycle, label=f'finite elements (mean {fe[kind].cycle.mean:.3g} N/m)',
                            cycles=cycles)
        ax.axhline(PAPER_MEANS[kind], color='tab:green', ls='-.', lw=1,
                   label=f'paper-implied mean (Eq. 9) {PAPER_MEANS[kind]:.3g} N/m')
        ax.set(title=titles[kind], xlabel='pinion roll angle [deg]', ylabel='mesh stiffness [N/m]')
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc='center left', bbox_to_anchor=(1.01, 0.5))  # beside, not over the curves
    save(fig, path)
