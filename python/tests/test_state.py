"""granhcs.State: the extended-XYZ and ASE round trips in memory, and ASE → run → ASE."""

import numpy as np
import pytest

import granhcs

ase = pytest.importorskip("ase") if __import__("os").environ.get("GRANHCS_REQUIRE_PYTHON") != "1" else __import__("ase")


def test_extxyz_text_round_trips_exactly():
    rng = np.random.default_rng(1)
    s = granhcs.State(rng.uniform(0, 7, (120, 3)), rng.normal(size=(120, 3)), 7.0)
    back = granhcs.State.from_extxyz(s.to_extxyz())
    assert back.box == 7.0
    assert np.array_equal(back.positions, s.positions)
    assert np.array_equal(back.velocities, s.velocities)


def test_ase_round_trip_in_memory_is_exact():
    rng = np.random.default_rng(2)
    s = granhcs.State(rng.uniform(0, 9, (150, 3)), rng.normal(size=(150, 3)), 9.0)
    atoms = s.to_ase()
    assert len(atoms) == 150 and np.allclose(atoms.cell.lengths(), 9.0) and atoms.pbc.all()
    np.testing.assert_array_equal(atoms.get_velocities(), s.velocities)
    back = granhcs.State.from_ase(atoms)
    assert np.array_equal(back.positions, s.positions)
    assert np.array_equal(back.velocities, s.velocities)


def test_an_ordinary_ase_atoms_is_read_as_its_file_would_be():
    from ase import Atoms

    rng = np.random.default_rng(3)
    atoms = Atoms("X" * 100, positions=rng.uniform(0, 8, (100, 3)), cell=[8, 8, 8], pbc=True)
    atoms.set_masses([1.0] * 100)
    atoms.set_velocities(rng.normal(size=(100, 3)))
    s = granhcs.State.from_ase(atoms)
    assert s.n == 100 and s.box == 8.0
    np.testing.assert_allclose(s.velocities, atoms.get_velocities(), rtol=1e-12)
    with pytest.raises(ValueError, match="cube|cubic"):
        granhcs.State.from_ase(Atoms("X" * 2, positions=[[0, 0, 0], [1, 1, 1]], cell=[8, 8, 9], pbc=True))


def test_ase_to_run_to_ase():
    from ase import Atoms

    start = granhcs.run(backend="edmd", e=0.4, phi=0.05, n=200, cpp=10, melt_cpp=10, progress=False, no_spectra=True).state
    atoms = start.to_ase()
    r = granhcs.run(start=granhcs.State.from_ase(atoms), backend="edmd", e=0.4, cpp=20, sample_every=5, progress=False)
    assert r.n == 200 and r.cpp_reached >= 20
    assert r.scene["from"] is not None
    out = r.state.to_ase()
    assert isinstance(out, Atoms) and len(out) == 200
    np.testing.assert_allclose(out.cell.lengths(), start.box)
    assert not np.array_equal(out.get_velocities(), atoms.get_velocities())
    again = granhcs.State.from_ase(out)
    assert np.array_equal(again.velocities, r.state.velocities)
