"""The configuration schema: defaults, files, overrides and rejected values."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from antibacklash_ros.config import Config, ConfigError, config_from_mapping, load_config
from antibacklash_ros.model.mechanism import Mechanism

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_default_file_is_the_schema_default() -> None:
    """config/antibacklash.yaml (a ROS 2 parameter file) holds exactly the schema's defaults."""
    assert load_config(ROOT / 'config' / 'antibacklash.yaml') == Config()


def test_plain_mapping_and_parameter_file_are_the_same() -> None:
    """The same sections, plain or under /**: ros__parameters:, give one configuration."""
    sections = {'preload': {'delta1': 1.5e-6}, 'input': {'torque': 10}}
    wrapped = {'/**': {'ros__parameters': sections}}
    assert config_from_mapping(sections) == config_from_mapping(wrapped)
    assert config_from_mapping(sections).input.torque == 10.0


@pytest.mark.parametrize(
    ('override', 'words'),
    [
        ('preload.delta1=-1e-6', ['preload.delta1', '-1e-06', '[0, 0.001]']),
        ('pinion.teeth=2.5', ['pinion.teeth', '2.5', 'whole number']),
        ('stiffness.pinion_pinion.model=fem', ['stiffness.pinion_pinion.model', 'fem', "'wave'"]),
        ('integrator.time_step=0', ['integrator.time_step', '0', 'out of range']),
        ('input.torque=.nan', ['input.torque', 'nan', 'finite']),
        ('damping.when_separated=3', ['damping.when_separated', 'true or false']),
        ('stiffness.phases=[0, 0.5]', ['stiffness.phases', '4 numbers']),
        ('pinion.colour=red', ['pinion.colour', 'no such configuration field']),
        ('travel.minimum=0.2', ['travel.minimum', 'travel.maximum']),
        ('load.coulomb=1e6', ['load.coulomb', 'load.coulomb_velocity', 'too stiff']),
        ('input.command_timeout=1e-9', ['input.command_timeout', 'two ticks', '0.002 s']),
        ('node.real_time_factor=100', ['node.real_time_factor', 'node.max_backlog = 0.05 s', '0.2 s']),
    ],
)
def test_bad_values_are_rejected_naming_field_value_and_range(override: str, words: list[str]) -> None:
    """Every bad value fails on load with a message naming what is wrong."""
    with pytest.raises(ConfigError) as err:
        load_config(overrides=[override])
    for word in words:
        assert word in str(err.value)


def test_unreadable_files_are_config_errors(tmp_path: Path) -> None:
    """A missing file and a file that is not YAML are reported as configuration errors."""
    with pytest.raises(ConfigError, match='cannot read'):
        load_config(tmp_path / 'missing.yaml')
    bad = tmp_path / 'bad.yaml'
    bad.write_text('pinion: [1, 2\n')
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_config(bad)


def test_inertia_is_a_disc_of_the_pitch_diameter() -> None:
    """I = m (r_o^2 + r_i^2) / 2 with r_o = Z m / 2 = 24 mm (the paper gives no inertia)."""
    mech = Mechanism.from_config(load_config(overrides=['pinion.bore_diameter=0.01']))
    assert mech.inertias[0] == pytest.approx(0.5 * 0.222 * (0.024**2 + 0.005**2), rel=1e-12)


def test_force_balanced_preload() -> None:
    """delta2 = delta1 k12 / k24 (MODEL.md) and the paper's printed inverse."""
    force = Mechanism.from_config(load_config(overrides=['stiffness.pinion_pinion.model=constant',
                                                         'stiffness.rack_pinion.model=constant']))
    assert force.preloads(2e-6)[2] == pytest.approx(2e-6 * 4.48e8 / 5.68e8, rel=1e-12)
    paper = Mechanism.from_config(load_config(overrides=['preload.balance=paper']))
    assert paper.preload_ratio == pytest.approx(1 / force.preload_ratio, rel=1e-4)


@pytest.mark.parametrize('abscissa', ['fraction', 'roll_angle'])
def test_stiffness_table_from_csv(tmp_path: Path, abscissa: str) -> None:
    """A CSV table k = k0 (1 + a cos 2 pi u) keeps its analytic mean k0 and its shape."""
    u = np.arange(48) / 48
    k = 4e8 * (1 + 0.2 * np.cos(2 * math.pi * u))
    x = u if abscissa == 'fraction' else u * 2 * math.pi / 24
    table = tmp_path / 'k.csv'
    np.savetxt(table, np.column_stack([x, k]), delimiter=',', header=f'{abscissa},stiffness', comments='')
    mech = Mechanism.from_config(load_config(overrides=[
        'stiffness.pinion_pinion.model=table', f'stiffness.pinion_pinion.table_file={table}',
        f'stiffness.pinion_pinion.table_abscissa={abscissa}']))
    assert mech.mean_stiffness[0] == pytest.approx(4e8, rel=1e-9)
    probe = np.array([0.0, 0.125, 0.5, 0.77])
    np.testing.assert_allclose(mech.splines[0](probe), 4e8 * (1 + 0.2 * np.cos(2 * math.pi * probe)), rtol=1e-5)


def test_bad_stiffness_table_is_rejected(tmp_path: Path) -> None:
    """Negative stiffness in a table is a clear error."""
    table = tmp_path / 'k.csv'
    table.write_text('0,1e8\n0.25,-1e8\n0.5,1e8\n0.75,1e8\n')
    with pytest.raises(ConfigError, match='positive'):
        Mechanism.from_config(load_config(overrides=['stiffness.pinion_pinion.model=table',
                                                     f'stiffness.pinion_pinion.table_file={table}']))


def _table_mechanism(table: Path, *extra: str) -> Mechanism:
    return Mechanism.from_config(load_config(overrides=['stiffness.pinion_pinion.model=table',
                                                        f'stiffness.pinion_pinion.table_file={table}', *extra]))


def test_a_table_whose_spline_leaves_positive_stiffness_is_refused(tmp_path: Path) -> None:
    """Rows of 1e7 and 1e9 N/m with a jump between them: the periodic cubic spline through them
    overshoots to -9e7 N/m, which was simulated as it was (TE of kilometres, a min-preload search
    that never ended), or failed as 'math domain error' where its mean went negative. Refused,
    naming the field and the way out; linear interpolation of the same rows is positive and taken."""
    table = tmp_path / 'k.csv'
    table.write_text('fraction,k\n0,1e7\n0.1,1e7\n0.2,1e9\n0.5,1e9\n0.6,1e7\n0.7,1e7\n')
    with pytest.raises(ConfigError, match=r'pinion_pinion.table_file.*goes to -[0-9.e+]+ N/m.*linear'):
        _table_mechanism(table)
    mech = _table_mechanism(table, 'stiffness.pinion_pinion.table_interpolation=linear')
    u = (np.arange(10000) + 0.5) / 10000
    assert mech.splines[0](u).min() == pytest.approx(1e7, rel=1e-6)  # the rows' own minimum, linear between them


def test_a_table_row_one_cycle_on_must_repeat_the_first(tmp_path: Path) -> None:
    """A row at fraction 1 is the first row one period on: a different value was dropped silently."""
    table = tmp_path / 'k.csv'
    table.write_text('0,4e8\n0.25,4e8\n0.5,4e8\n0.75,4e8\n1.0,8e8\n')
    with pytest.raises(ConfigError, match=r'must repeat its stiffness.*8e\+08 against 4e\+08'):
        _table_mechanism(table)
    table.write_text('0,4e8\n0.25,5e8\n0.5,4e8\n0.75,5e8\n1.0,4e8\n')
    assert _table_mechanism(table).mean_stiffness[0] == pytest.approx(4.5e8, rel=1e-3)


def test_table_values_in_other_units_are_refused_or_warned_of(tmp_path: Path) -> None:
    table = tmp_path / 'k.csv'
    table.write_text('0,4.48e14\n0.25,4.48e14\n0.5,4.48e14\n0.75,4.48e14\n')
    with pytest.raises(ConfigError, match='above 1e\\+12 N/m'):
        _table_mechanism(table)
    table.write_text('0,448\n0.25,448\n0.5,448\n0.75,448\n')  # N/um written as N/m
    with pytest.warns(UserWarning, match='N/um needs a factor 1e6'):
        _table_mechanism(table)


def test_a_spline_dipping_below_every_row_is_warned_of(tmp_path: Path) -> None:
    """Rows over a third of the cycle, extrapolated periodically: the cubic dips to 2.6e8 N/m
    between 0.4 and 1.1 where every row is 4e8 or more."""
    table = tmp_path / 'k.csv'
    table.write_text('0.1,4e8\n0.2,5e8\n0.3,6e8\n0.4,5e8\n')
    with pytest.warns(UserWarning, match=r'dips to 2\.[0-9]+e\+08 N/m.*below the smallest row'):
        _table_mechanism(table)


def test_wave_keeps_its_mean_and_contact_ratio() -> None:
    """The wave's mean is the configured mean; two pairs carry for eps - 1 of the cycle."""
    mech = Mechanism.from_config(load_config())
    assert mech.mean_stiffness[0] == pytest.approx(4.48e8, rel=1e-4)
    u = (np.arange(20000) + 0.5) / 20000
    k = mech.splines[0](u)
    single = 4.48e8 / ((2 - 1.97) + 1.4 * 0.97)
    assert k.min() == pytest.approx(single, rel=1e-2)  # the spline rings slightly at the ramp corners
    assert np.mean(k > single * 1.2) == pytest.approx(0.97, abs=0.021)  # contact switches smoothed


def test_dump_round_trips() -> None:
    """A dumped parameter file reads back to the same configuration."""
    from antibacklash_ros.config import dump_ros_parameters, replace_fields

    config = replace_fields(Config(), {'preload.delta1': 1.25e-6, 'stiffness.phases': [0, 0.5, 0.25, 0.75]})
    assert config_from_mapping(yaml.safe_load(dump_ros_parameters(config))) == config


def test_geometry_contact_ratio_can_be_imposed() -> None:
    """stiffness.*.geometry_contact_ratio: two pairs carry for eps - 1 of the geometry's cycle."""
    import warnings

    from antibacklash_ros.model.geometry_adapter import mesh_cycles

    config = load_config(overrides=['stiffness.pinion_pinion.geometry_contact_ratio=1.97'])
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')  # the 24-tooth pinion at 14.5 deg is undercut
        pp, rp = mesh_cycles(config)
    assert pp.contact_ratio == pytest.approx(1.97)
    assert np.mean(pp.double_contact) == pytest.approx(0.97, abs=0.01)
    assert rp.contact_ratio == pytest.approx(rp.geometric_contact_ratio)
    with pytest.raises(ConfigError, match='geometry_contact_ratio'):
        load_config(overrides=['stiffness.rack_pinion.geometry_contact_ratio=0.5'])


@pytest.mark.parametrize('kind', ['torque', 'preload', 'rack_force'])
def test_commands_accepted_is_check_command_value_by_value(kind):
    """The replay's rule over many commands at once takes exactly the values the node's
    check_command takes: the bounds themselves and the next numbers past them, zero and minus
    zero, NaN and the infinities."""
    from antibacklash_ros.config.schema import InputConfig, check_command, commands_accepted

    limits = InputConfig()
    bound = {'torque': limits.max_torque, 'preload': limits.max_preload, 'rack_force': limits.max_rack_force}[kind]
    edges = [0.0, -0.0, bound, -bound, np.nextafter(bound, np.inf), np.nextafter(bound, 0.0),
             -np.nextafter(bound, np.inf), -np.nextafter(bound, 0.0), 5e-324, -5e-324, 1e300, -1e300,
             np.nan, np.inf, -np.inf, 0.5 * bound, -0.5 * bound]
    values = np.array(edges + list(np.random.default_rng(3).uniform(-2 * bound, 2 * bound, 200)))

    def node_takes(value: float) -> bool:
        try:
            check_command(kind, value, limits)
        except ConfigError:
            return False
        return True

    expected = np.array([node_takes(float(v)) for v in values])
    assert expected.any() and not expected.all()
    # the rule as the README states it: finite, |value| within the bound (the preload in [0, bound])
    with np.errstate(invalid='ignore'):
        low = 0.0 if kind == 'preload' else -bound
        written = np.isfinite(values) & (values >= low) & (values <= bound)
    assert np.array_equal(expected, written)
    assert np.array_equal(commands_accepted(kind, values, limits), expected)


def test_a_command_timeout_of_two_ticks_is_the_shortest() -> None:
    """At 1 kHz: 0 (off) and 2 ms are taken, just under 2 ms is not; at 100 Hz 20 ms is the least."""
    assert load_config(overrides=['input.command_timeout=0']).input.command_timeout == 0.0
    assert load_config(overrides=['input.command_timeout=0.002']).input.command_timeout == 0.002
    with pytest.raises(ConfigError, match='two ticks'):
        load_config(overrides=['input.command_timeout=0.00199'])
    with pytest.raises(ConfigError, match='0.02 s'):
        load_config(overrides=['input.command_timeout=0.01', 'node.publish_rate=100'])


def test_exponents_without_a_dot_are_numbers_in_files(tmp_path: Path) -> None:
    """``1e-6`` in a configuration or ROS 2 parameter file is the number, as rcl reads it for the
    node (PyYAML alone reads YAML 1.1, where it is text, and the file was refused), ``3E+5``
    and lists too; quoted, it stays text and is refused."""
    plain = tmp_path / 'plain.yaml'
    plain.write_text('preload:\n  delta1: 1e-6\nload:\n  force: -3E+2\nstiffness:\n  phases: [0, 25e-2, 0, 0.5]\n')
    config = load_config(plain)
    assert (config.preload.delta1, config.load.force, config.stiffness.phases) == (1e-6, -300.0, (0, 0.25, 0, 0.5))
    ros = tmp_path / 'ros.yaml'
    ros.write_text('/**:\n  ros__parameters:\n    preload:\n      delta1: 5e-7\n')
    assert load_config(ros).preload.delta1 == 5e-7
    quoted = tmp_path / 'quoted.yaml'
    quoted.write_text('preload:\n  delta1: "1e-6"\n')
    with pytest.raises(ConfigError, match='preload.delta1'):
        load_config(quoted)


def test_a_parameter_file_gives_the_twin_its_sections(tmp_path: Path) -> None:
    """As rcl does for the node: every section for the twin (/**, its name, in a namespace or
    /ns/*), merged in file order with the later winning; other nodes' sections ignored; rclpy's
    own use_sim_time skipped (such files were refused: '/**: unknown field'); a file with no
    section for the twin refused, naming its sections (one for /other_node was applied)."""
    path = tmp_path / 'params.yaml'
    path.write_text(
        '/**:\n  ros__parameters:\n    use_sim_time: true\n    input:\n      torque: 10.0\n    pinion.mass: 0.3\n'
        'robot_state_publisher:\n  ros__parameters:\n    publish_frequency: 30.0\n'
        '/axis2/antibacklash_twin:\n  ros__parameters:\n    input.torque: 12.0\n    preload: {delta1: 3.0e-6}\n'
        '/axis2/*:\n  ros__parameters:\n    input: {max_torque: 500.0}\n')
    config = load_config(path)
    assert (config.input.torque, config.pinion.mass, config.preload.delta1, config.input.max_torque) == \
        (12.0, 0.3, 3e-6, 500.0)
    other = tmp_path / 'other.yaml'
    other.write_text('/other_node:\n  ros__parameters:\n    input:\n      torque: 10.0\n')
    with pytest.raises(ConfigError, match=r'other.yaml: .*no section for antibacklash_twin.*/other_node'):
        load_config(other)


def test_a_real_time_factor_needs_a_backlog_of_two_ticks() -> None:
    """At 1 kHz and the default node.max_backlog 0.05 s: 25 is the most (two ticks of 0.025 s),
    0 (as fast as possible) always; a larger backlog or a faster rate (shorter ticks) allows more."""
    assert load_config(overrides=['node.real_time_factor=25']).node.real_time_factor == 25.0
    assert load_config(overrides=['node.real_time_factor=0']).node.real_time_factor == 0.0
    with pytest.raises(ConfigError, match='every tick is an overrun'):
        load_config(overrides=['node.real_time_factor=25.5'])
    assert load_config(overrides=['node.real_time_factor=100', 'node.max_backlog=0.2']).node.max_backlog == 0.2
    assert load_config(overrides=['node.real_time_factor=100', 'node.publish_rate=4000']).node.publish_rate == 4000


def test_a_key_given_twice_is_refused(tmp_path: Path) -> None:
    """pinion: {mass: 1.0, mass: 2.0} was read as 2.0 without a word (PyYAML keeps the last;
    YAML 1.2 forbids duplicates): refused with the key and its line, in one line (YAML errors
    spanned 4-5)."""
    path = tmp_path / 'twice.yaml'
    path.write_text('pinion:\n  mass: 1.0\n  mass: 2.0\n')
    with pytest.raises(ConfigError, match=r"twice.yaml: not valid YAML .*'mass' given twice.*line 3") as err:
        load_config(path)
    assert '\n' not in str(err.value)
    assert load_config(overrides=['pinion.mass=2.0']).pinion.mass == 2.0  # one key is fine


def test_replace_fields_checks_what_it_sets_and_the_whole() -> None:
    """replace_fields sets only the given fields (sections it does not touch are kept as they
    are, which the map's keys rely on) and still refuses a bad value or an inconsistent whole."""
    from antibacklash_ros.config import replace_fields

    base = load_config()
    new = replace_fields(base, {'input.torque': 12, 'stiffness.pinion_pinion.mean': 6e8})
    assert new.input.torque == 12.0 and isinstance(new.input.torque, float)
    assert new.stiffness.pinion_pinion.mean == 6e8 and new.stiffness.rack_pinion is base.stiffness.rack_pinion
    assert new.pinion is base.pinion and new == load_config(overrides=['input.torque=12',
                                                                       'stiffness.pinion_pinion.mean=6e8'])
    with pytest.raises(ConfigError, match='input.torque'):
        replace_fields(base, {'input.torque': 'twelve'})
    with pytest.raises(ConfigError, match='travel.minimum'):
        replace_fields(base, {'travel.minimum': 1.0, 'travel.maximum': 0.5})
    with pytest.raises(ConfigError, match='input.max_torque|input.torque'):
        replace_fields(base, {'input.max_torque': 10.0})  # the torque in force (24) is above it
    with pytest.raises(ConfigError, match='no_such'):
        replace_fields(base, {'input.no_such': 1.0})


@pytest.mark.parametrize(('text', 'value'), [('1e-6', 1e-6), ('012', 10), ('08', 8.0), ('0x1A', 26), ('.5', 0.5),
                                             ('-.inf', -math.inf), ('1:30', '1:30'), ('1_000e-9', '1_000e-9'),
                                             ('0b101', '0b101'), ('12', 12), ('+3E+5', 3e5)])
def test_numbers_are_read_as_rcl_reads_a_parameter_file(text: str, value: object) -> None:
    """rcl takes an integer as strtol(base 0) does (012 octal, 0x hex) and a float as strtod does;
    PyYAML's YAML 1.1 also read 1:30 as 90 and 1_000e-9 as 1e-6, which rcl keeps as text (the
    node would refuse the file the command line ran)."""
    import warnings

    from antibacklash_ros.config.loader import safe_load_yaml

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        got = safe_load_yaml(text)
    assert got == value and type(got) is type(value)
    assert bool(caught) == (text == '012')  # an octal number is said: it is rarely meant


@pytest.mark.parametrize('override', ['initial.speed=1:30', 'preload.delta1=1_000e-9'])
def test_numbers_rcl_keeps_as_text_are_refused(override: str) -> None:
    with pytest.raises(ConfigError, match='expected a number'):
        load_config(overrides=[override])


@pytest.mark.parametrize(('kind', 'field'), [('split_pinion', 'mechanism.split_pinion.preload_torque'),
                                             ('dual_pinion', 'mechanism.dual_pinion.bias_torque')])
def test_an_n_m_preload_in_a_configuration_obeys_the_rule_of_its_command(kind: str, field: str) -> None:
    """The node refuses a preload command above input.max_torque for these kinds; the same value
    in a configuration (the command at start) ran (5000 N m against 1000)."""
    with pytest.raises(ConfigError, match=rf'{field} = 5000 N\*m: allowed \[0, 1000\]'):
        load_config(overrides=[f'mechanism.kind={kind}', f'{field}=5000'])
    assert load_config(overrides=[f'mechanism.kind={kind}', f'{field}=5000', 'input.max_torque=6000'])
    assert load_config(overrides=[f'{field}=5000'])  # the three-pinion does not read it
