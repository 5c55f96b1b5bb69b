"""Make the foreign-format fixtures of tests/all/dump.rs from one known state.

Run from the repository root:  python3 tests/data/make_fixtures.py   (needs `pip install ase`;
made with ASE 3.30.0, NumPy 2.4).

The state is defined by a formula that tests/all/dump.rs repeats in Rust (`known_state`):
    N = 64, L = 7.5, for j = 0..N-1:
    x_j = L * frac(j*A + 0.1), y_j = L * frac(j*B + 0.2), z_j = L * frac(j*C + 0.3)
    v_j = (sin(j + 1), cos(2j + 1), sin(3j + 0.5))
with A = 0.6180339887498949, B = 0.7548776662466927, C = 0.5698402909980532 (fractional parts
of irrationals, so the points spread without a lattice).

Files written:
- ase_state.extxyz: ase.io.write of Atoms('X64') with masses 1 and momenta m*v (ASE stores
  momenta, not velocities, and writes numbers with 8 decimals).
- ase_state_mass2.extxyz: the same state with masses 2 (momenta 2v), to test p/m.
- lammps_state.dump: a LAMMPS text dump as `dump 1 all custom 1 lammps_state.dump id type x y z
  vx vy vz` with `dump_modify 1 format float %.15g` would write it (LAMMPS manual, dump command:
  ITEM: TIMESTEP / NUMBER OF ATOMS / BOX BOUNDS pp pp pp / ATOMS <columns>), with the box from
  -L/2 to L/2, the atoms in a shuffled order (LAMMPS does not sort by id), and a second frame
  that the reader must ignore.
- expected_spectra.json: R(1..4) and P(1..4) of the state (m = 1) by a plain NumPy sum over all
  modes of each shell: an implementation independent of ours.

`python3 tests/data/make_fixtures.py --check-ours` instead reads ours_state.extxyz (written by our
writer, kept current by the test our_writer_still_writes_the_golden_file_that_ase_was_checked_on)
with ASE and checks that it sees the cubic box, the positions and the velocities (in
atoms.arrays["velo"] and get_velocities()) of the same state.
"""
import sys
import json
import math
import os

import numpy as np
import ase
from ase import Atoms
import ase.io

HERE = os.path.dirname(os.path.abspath(__file__))
N, L = 64, 7.5
A, B, C = 0.6180339887498949, 0.7548776662466927, 0.5698402909980532


def known_state():
    pos = np.zeros((N, 3))
    vel = np.zeros((N, 3))
    for j in range(N):
        pos[j] = [L * ((j * A + 0.1) % 1.0), L * ((j * B + 0.2) % 1.0), L * ((j * C + 0.3) % 1.0)]
        vel[j] = [math.sin(j + 1), math.cos(2 * j + 1), math.sin(3 * j + 0.5)]
    return pos, vel


def spectra(pos, vel, shells=4):
    r = [0.0] * shells
    p = [0.0] * shells
    for a in range(-shells, shells + 1):
        for b in range(-shells, shells + 1):
            for c in range(-shells, shells + 1):
                n2 = a * a + b * b + c * c
                if n2 == 0 or n2 > shells * shells:
                    continue
                s = next(s for s in range(1, shells + 1) if n2 <= s * s)
                k = 2 * math.pi / L * np.array([a, b, c])
                phase = np.exp(1j * pos @ k)
                rho = phase.sum() / (2 * math.pi)
                mom = (vel * phase[:, None]).sum(axis=0) / (2 * math.pi)
                r[s - 1] += abs(rho) ** 2
                p[s - 1] += float(np.sum(np.abs(mom) ** 2))
    return r, p


def main():
    pos, vel = known_state()
    for name, mass in [("ase_state.extxyz", 1.0), ("ase_state_mass2.extxyz", 2.0)]:
        atoms = Atoms("X%d" % N, positions=pos, cell=[L, L, L], pbc=True)
        atoms.set_masses([mass] * N)
        atoms.set_momenta(vel * mass)
        atoms.info["Time"] = 12.5
        ase.io.write(os.path.join(HERE, name), atoms, format="extxyz")

    order = np.random.default_rng(7).permutation(N)
    with open(os.path.join(HERE, "lammps_state.dump"), "w") as f:
        for frame, shift in [(1000, 0.0), (2000, 0.5)]:
            f.write("ITEM: TIMESTEP\n%d\nITEM: NUMBER OF ATOMS\n%d\n" % (frame, N))
            f.write("ITEM: BOX BOUNDS pp pp pp\n")
            for _ in range(3):
                f.write("%.15g %.15g\n" % (-L / 2, L / 2))
            f.write("ITEM: ATOMS id type x y z vx vy vz\n")
            for j in order:
                x = (pos[j] + shift) % L - L / 2
                v = vel[j]
                f.write("%d 1 %.15g %.15g %.15g %.15g %.15g %.15g\n" % (j + 1, *x, *v))

    r, p = spectra(pos, vel)
    with open(os.path.join(HERE, "expected_spectra.json"), "w") as f:
        json.dump({"n": N, "box": L, "R": r, "P": p}, f, indent=1)
        f.write("\n")


def check_ours():
    atoms = ase.io.read(os.path.join(HERE, "ours_state.extxyz"), format="extxyz")
    pos, vel = known_state()
    assert np.allclose(atoms.cell.array, np.diag([L, L, L]), rtol=0, atol=1e-15), atoms.cell
    assert np.allclose(atoms.get_positions(), pos, rtol=0, atol=1e-14)
    assert np.allclose(atoms.arrays["velo"], vel, rtol=0, atol=1e-15)
    # ASE's own velocities: the momenta and masses columns (mass 1).
    assert np.allclose(atoms.get_velocities(), vel, rtol=0, atol=1e-15)
    assert atoms.info["Time"] == 12.5 and atoms.info["cpp"] == 40.0, atoms.info
    print("ASE %s reads ours_state.extxyz: box, %d positions and velocities match" % (ase.__version__, len(atoms)))


if __name__ == "__main__":
    if "--check-ours" in sys.argv[1:]:
        check_ours()
    else:
        main()
