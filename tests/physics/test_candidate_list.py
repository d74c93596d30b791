"""The tightened candidate list (kernels.candidates) never misses a touching pair.

The reference is the Perram-Wertheim contact function (kernels.overlap), a separate algorithm
from both the centre-line filter and the narrow phase: F < 1 exactly when two ellipsoids
overlap.
"""

import math

import numpy as np
import pytest
from contact_helpers import make_case

from edem_cli.build import build, random_rotations
from edem_cli.config import validate_case
from edem_cli.kernels.candidates import motion_squared, within_skin_along_centre_line
from edem_cli.kernels.overlap import contact_function
from edem_cli.kernels.quaternion import multiply, rotation_matrix
from edem_cli.perf.lattices import lattice_case
from edem_cli.stages.detect import SKIN_FRACTION, ContactList, detect, rotation_reach
from edem_cli.stepper import Stepper

MM = 1e-3


def _crowd(seed: int, count: int = 80):
    """Ellipsoids of aspect ratio 1 to 4 at random orientations in a box, some overlapping
    (no centre inside another body: the centres are farther apart than the larger bounding
    radius); the contact list built, the forces not evaluated."""
    rng = np.random.default_rng(seed)
    quats = random_rotations(rng, count)
    half = 1.1 * MM * count ** (1 / 3)
    particles, centres, radii = [], [], []
    while len(particles) < count:
        k = len(particles)
        shape = [rng.uniform(0.4, 1.6) * MM, rng.uniform(0.4, 1.0) * MM, 0.4 * MM]
        if k % 5 == 0:
            shape = [0.6 * MM] * 3
        x = rng.uniform(-half, half, 3)
        if any(np.linalg.norm(x - y) < max(r, max(shape)) for y, r in zip(centres, radii)):
            continue
        centres.append(x)
        radii.append(max(shape))
        particles.append(
            {"semi_axes": shape, "position": x.tolist(), "orientation": quats[k].tolist()}
        )
    state, sim = build(validate_case(make_case(particles, allow_initial_overlap=True), "test"))
    stepper = Stepper(state, sim)
    # The list alone: these overlaps are too deep for the force law, which is not under test.
    detect(state, sim, stepper.contacts)
    return stepper


def _overlapping(state) -> set[tuple[int, int]]:
    """All pairs i < j with F_AB < 1, by brute force over the N^2 pairs."""
    found = set()
    for i in range(state.count):
        for j in range(i + 1, state.count):
            if (
                contact_function(
                    state.semi_axes[i],
                    state.quaternion[i],
                    state.semi_axes[j],
                    state.quaternion[j],
                    state.position[j] - state.position[i],
                )
                < 1
            ):
                found.add((i, j))
    return found


def _turn(q: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """q composed with a turn by angle about the unit axis (kernels.quaternion.multiply):
    the two orientations differ by that angle, |q . q_new| = cos(angle / 2)."""
    turn = np.append(math.sin(angle / 2) * axis, math.cos(angle / 2))
    return multiply(q, turn)


@pytest.mark.parametrize("seed", range(3))
def test_dropped_pairs_are_at_least_a_skin_apart(seed):
    """Moving one body of a dropped pair by 0.999 skin towards the other, along the centre
    line or any of 20 random directions, never makes them overlap: they are a skin apart."""
    stepper = _crowd(seed)
    state = stepper.state
    skin = SKIN_FRACTION * state.semi_axes.max()
    bounding = state.semi_axes.max(axis=1)
    i, j = np.triu_indices(state.count, 1)
    d = state.position[j] - state.position[i]
    near = np.linalg.norm(d, axis=1) < bounding[i] + bounding[j] + skin
    pairs = np.stack((i[near], j[near]), axis=1).astype(np.int64)
    keep = within_skin_along_centre_line(
        pairs,
        state.position,
        state.quaternion,
        state.semi_axes,
        bounding == state.semi_axes.min(axis=1),
        skin,
        np.ones(3),
        np.zeros(3, bool),
    )
    dropped = pairs[~keep]
    assert len(dropped) > 20 and keep.sum() > 20
    # The same pairs with every other body moved by a period of a periodic x axis.
    box = np.array([0.1, 1.0, 1.0])
    images = state.position + np.outer(np.arange(state.count) % 2, box * [1, 0, 0])
    assert np.array_equal(
        keep,
        within_skin_along_centre_line(
            pairs,
            images,
            state.quaternion,
            state.semi_axes,
            bounding == state.semi_axes.min(axis=1),
            skin,
            box,
            np.array([True, False, False]),
        ),
    )
    rng = np.random.default_rng(seed)
    for a, b in dropped:
        r = state.position[b] - state.position[a]
        directions = np.vstack((r / np.linalg.norm(r), rng.normal(size=(20, 3))))
        for u in directions / np.linalg.norm(directions, axis=1)[:, None]:
            shifted = r - 0.999 * skin * u * np.sign(u @ r)
            assert (
                contact_function(
                    state.semi_axes[a],
                    state.quaternion[a],
                    state.semi_axes[b],
                    state.quaternion[b],
                    shifted,
                )
                >= 1.0
            )


def test_rotation_chord_is_the_largest_surface_displacement():
    """motion_squared's rotation term is 2 a sin(theta/2): exact for the tip of the long axis
    turned about a perpendicular axis, and an upper bound on every surface point's
    displacement (dense sampling) for random rotations."""
    semi = np.array([1.5, 0.7, 0.4])
    identity = np.array([0.0, 0.0, 0.0, 1.0])
    for angle in (1e-6, 1e-3, 0.2, 1.0):
        q = _turn(identity, np.array([0.0, 0.0, 1.0]), angle)
        tip = np.array([semi[0], 0.0, 0.0])
        moved = rotation_matrix(q).T @ tip - tip
        bound = math.sqrt(motion_squared(0.0, tuple(q), tuple(identity), 2 * semi[0]))
        assert bound == pytest.approx(np.linalg.norm(moved), rel=1e-9)
        assert bound == pytest.approx(2 * semi[0] * math.sin(angle / 2), rel=1e-9)
    rng = np.random.default_rng(7)
    u = rng.normal(size=(4000, 3))
    surface = semi * u / np.linalg.norm(u, axis=1)[:, None]
    for q_ref, q in zip(random_rotations(rng, 50), random_rotations(rng, 50)):
        # The same body points in the inertial frame at the two orientations.
        before = surface @ rotation_matrix(q_ref)
        after = surface @ rotation_matrix(q)
        largest = np.linalg.norm(after - before, axis=1).max()
        bound = math.sqrt(motion_squared(0.0, tuple(q), tuple(q_ref), 2 * semi.max()))
        assert largest <= bound * (1 + 1e-12)
        assert largest >= 0.4 * bound
    # A displacement adds to the chord; a sphere (reach 0) has the displacement alone.
    assert motion_squared(4.0, tuple(identity), tuple(identity), 3.0) == 4.0
    assert motion_squared(4.0, tuple(q), tuple(q_ref), 0.0) == 4.0
    assert math.isnan(motion_squared(math.nan, tuple(q), (math.nan,) * 4, 3.0))


def test_detect_keeps_the_list_for_moves_within_the_bound():
    """Every particle moves and turns so that its motion bound is 0.999 skin/2 (split at
    random between the two), towards the middle: detect keeps the list, and every
    overlapping pair is in it."""
    stepper = _crowd(10)
    state, sim, contacts = stepper.state, stepper.sim, stepper.contacts
    budget = 0.999 * 0.5 * SKIN_FRACTION * contacts.largest_bounding
    rng = np.random.default_rng(1)
    reach = rotation_reach(state.semi_axes)
    built = contacts.rebuilds
    for n in range(state.count):
        share = rng.uniform(0.0, 1.0) if reach[n] > 0 else 1.0
        direction = -state.position[n] / np.linalg.norm(state.position[n]) + 0.3 * rng.normal(
            size=3
        )
        state.position[n] += budget * share * direction / np.linalg.norm(direction)
        if reach[n] > 0:
            angle = 2 * math.asin(budget * (1 - share) / reach[n])
            axis = rng.normal(size=3)
            state.quaternion[n] = _turn(state.quaternion[n], axis / np.linalg.norm(axis), angle)
    detect(state, sim, contacts, None)
    assert contacts.rebuilds == built, "moves within the bound must keep the list"
    assert _overlapping(state) <= set(map(tuple, contacts.pairs.tolist()))


@pytest.mark.parametrize("seed", range(2))
def test_no_pair_outside_the_list_can_touch_within_the_bound(seed):
    """Per pair apart at the build, the two bodies close in on each other along their
    centre line and turn about random axes, each with a motion bound of 0.999 skin/2: a pair
    that then overlaps is in the list. Among those are pairs whose centre-line gap was
    positive at the build, which a filter without the skin margin would have dropped."""
    stepper = _crowd(30 + seed)
    state, contacts = stepper.state, stepper.contacts
    skin = SKIN_FRACTION * contacts.largest_bounding
    budget = 0.999 * 0.5 * skin
    reach = rotation_reach(state.semi_axes)
    listed = set(map(tuple, contacts.pairs.tolist()))
    rng = np.random.default_rng(seed)
    before = _overlapping(state)
    bounding = state.semi_axes.max(axis=1)
    closed, closed_from_a_gap = 0, 0
    for i in range(state.count):
        for j in range(i + 1, state.count):
            d = state.position[j] - state.position[i]
            dist = np.linalg.norm(d)
            if (i, j) in before or dist > bounding[i] + bounding[j] + 2 * skin:
                continue
            e = d / dist
            for trial in range(4):
                shares = (1.0, 1.0) if trial == 0 else rng.uniform(0.0, 1.0, 2)
                # A sphere's bound is its displacement alone: it moves the whole budget.
                shares = [share if reach[n] > 0 else 1.0 for n, share in zip((i, j), shares)]
                q = []
                for n, share in zip((i, j), shares):
                    axis = rng.normal(size=3)
                    angle = 2 * math.asin(budget * (1 - share) / reach[n]) if reach[n] else 0.0
                    q.append(_turn(state.quaternion[n], axis / np.linalg.norm(axis), angle))
                moved = d - budget * (shares[0] + shares[1]) * e
                if (
                    contact_function(state.semi_axes[i], q[0], state.semi_axes[j], q[1], moved)
                    < 1.0
                ):
                    assert (i, j) in listed
                    closed += 1
                    gap = within_skin_along_centre_line(
                        np.array([[i, j]]),
                        state.position,
                        state.quaternion,
                        state.semi_axes,
                        reach == 0,
                        0.0,
                        np.ones(3),
                        np.zeros(3, bool),
                    )
                    closed_from_a_gap += not gap[0]
    assert closed > 20 and closed_from_a_gap > 0


def test_moves_beyond_the_bound_rebuild_the_list():
    """Turning one ellipsoid so that its chord alone exceeds skin/2 triggers a rebuild, which
    takes the new orientation as its reference."""
    stepper = _crowd(20)
    state, sim, contacts = stepper.state, stepper.sim, stepper.contacts
    skin = SKIN_FRACTION * contacts.largest_bounding
    n = int(np.argmax(rotation_reach(state.semi_axes)))
    angle = 2 * math.asin(0.51 * skin / rotation_reach(state.semi_axes)[n])
    state.quaternion[n] = _turn(state.quaternion[n], np.array([0.0, 0.0, 1.0]), angle)
    built = contacts.rebuilds
    detect(state, sim, contacts, None)
    assert contacts.rebuilds == built + 1
    assert np.array_equal(contacts.reference_quaternion, state.quaternion)


def test_checkpoint_without_reference_orientations_rebuilds():
    """A contact list from a checkpoint written before reference orientations were kept
    carries on: its references read as never built, so the next detect rebuilds."""
    stepper = _crowd(21, count=20)
    arrays = stepper.contacts.arrays()
    del arrays["reference_quaternion"]
    contacts = ContactList.from_arrays(arrays, stepper.state)
    assert np.isnan(contacts.reference).all() and np.isnan(contacts.reference_quaternion).all()
    built = contacts.rebuilds
    detect(stepper.state, stepper.sim, contacts, None)
    assert contacts.rebuilds == built + 1
    assert set(map(tuple, contacts.pairs.tolist())) == set(
        map(tuple, stepper.contacts.pairs.tolist())
    )


@pytest.mark.parametrize("width", [3, 5])
def test_checkpoint_with_another_history_layout_restarts_its_contacts(width):
    """A checkpoint of an earlier edem whose contact history had another width (three numbers:
    the old spring; five: with the contact radius) resumes with every contact started again:
    its histories read as zero, never as numbers of another meaning, and the run steps on."""
    semi_axes, spacing = (5e-4,) * 3, (0.98e-3,) * 3  # touching neighbours, 2% overlap
    state, sim = build(validate_case(lattice_case(3, semi_axes, spacing), "test"))
    stepper = Stepper(state, sim)
    stepper.evaluate_forces()
    stepper.advance(5)
    arrays = stepper.contacts.arrays()
    pairs = len(arrays["pairs"])
    arrays["history"] = np.ones((pairs, width))
    arrays["wall_history"] = np.ones((*arrays["wall_history"].shape[:2], width))
    contacts = ContactList.from_arrays(arrays, stepper.state)
    assert contacts.history.shape == (pairs, stepper.contacts.history.shape[1])
    assert contacts.wall_history.shape[2] == stepper.contacts.history.shape[1]
    assert not contacts.history.any() and not contacts.wall_history.any()
    resumed = Stepper(stepper.state, stepper.sim, contacts)
    resumed.evaluate_forces()
    resumed.advance(5)
    assert np.isfinite(resumed.state.position).all()
    assert np.abs(resumed.contacts.history).max() > 0.0  # the springs load again
