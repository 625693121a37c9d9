"""Every tolerance and iteration cap of the trajectory optimisation, in one place.

Angles in rad, fingertip positions in mm, times in the splines' scaled time
(:data:`~ocp_hand.ocp.spline.TIME_SCALE_S`) or segment time (0 to 1 over a segment) as
each says; rates and accelerations in scaled units. The numpy path, the compiled kernel
(numba reads these when it compiles) and IPOPT's rounds read them from here.
"""

from __future__ import annotations

# ---- Key-frame conditioning

SINGULAR_RATIO = 1e-2
"""A key frame is degenerate when its fingertip Jacobian (w.r.t. the free joints) has
a condition number above 1 / SINGULAR_RATIO (within about 1.5 deg of the stretched
finger for the paper's index finger)."""
ON_BOUND_RAD = 1e-12
"""A key-frame angle this close to a joint bound [rad] sits on it (a clipped glove angle)."""
HELD_TOL = 1e-9
"""A joint on its bound forbids a way along the fingertip equality's free direction when
its component of the unit direction is beyond this
(:func:`~ocp_hand.ocp.conditioning.held_keyframes`)."""

# ---- The fast solver (numpy path and compiled kernel)

VIOLATION_ADD = 1e-12
"""A point joins the working set when it violates its bound by more than this [rad]
(scaled units for rates and accelerations)."""
VIOLATION_TOL = 1e-11
"""Largest violation accepted at the end [rad] (1e-11 rad = 6e-10 deg)."""
PING_PONG_SWAPS = 4
"""A QP whose most violated row is, this many exchanges in a row, the one that left two
exchanges before (two bound rows 1e-5 of a segment apart on one touch, each pushing the
other out at violations of 1e-12 rad) is at its round-off floor: from then on it adds
only rows violated by more than :data:`VIOLATION_TOL`, the violation an answer may keep
(the numpy path, :func:`~ocp_hand.ocp.fast.solve_qp`, and the compiled kernel's). Measured
on the tests' 200 random 3D grasps with it left out: such swaps run out the exchange
budget on 1 grasp in the kernel and 3 in the numpy path, which then fall back to IPOPT."""
CLUSTER_TAU = 1e-3
"""Bound rows of one segment, joint, order and side this close (segment time) form a
cluster on one touch, which the numpy path's QP makes one row at the peak where its rows
cycle (:func:`~ocp_hand.ocp.fast.solve_qp`; measured, 4 rows within 1.2e-5 on one of the
tests' 200 random 3D grasps, one of them violated by 1.7e-11 rad)."""
MULTIPLIER_TOL = 1e-10
"""A bound row leaves the working set when its multiplier is below minus this."""
STEP_TOL = 1e-10
"""SQP convergence: largest change of an unknown (scaled) between iterations."""
TIP_TOL_MM = 1e-9
"""SQP convergence: largest key-frame fingertip error [mm]."""
FLAT_STEP_TOL = 1e-18
"""SQP convergence at the round-off floor: a step whose quadratic form ``dz' H dz / 2``
is below this, on :data:`FLAT_STEPS` iterations in a row, moves only along directions the
objective hardly sees, and is round-off. Two key frames of a still hand leave such
directions: ``H``'s smallest eigenvalues are then 2e-7 against 3e4 (a quadratic in time
through both knots has no jerk), and the steps along them stay at 1e-7 (scaled) for ever,
above :data:`STEP_TOL`; their effect on the angles is below 1e-8 rad. At 1e-18 a step
along a direction with eigenvalue 0.01 or more is below 1.5e-8 (scaled)."""
FLAT_STEPS = 3
FLAT_GATE = 1e-6
"""Only steps smaller than this (largest change of an unknown, scaled) are tested for it:
the test costs a banded product a step, measured at about 1 ms of the 4-finger 12 s
clip's 6 ms solve when made on every step."""
MAX_EXCHANGES = 60
"""Working-set changes allowed per QP, plus 10 per segment, joint and bounded derivative,
before the solve counts as failed."""
MAX_MOVES = 12
"""With ``exact_touches``: moves of the bound rows onto the touches allowed per QP (numpy
path), per solve (compiled kernel) and per IPOPT solve; beyond them the rows stay where
they are. Measured on the tests' 200 random grasps and the bench's sliding window: most
touches settle in 2-5 moves; those that do not settle in 12 did not in 20 either (the
fast solver and IPOPT more than 1e-6 deg apart on 5 grasps with 12 or 20, 7 with 8), and
the window's p99 is 2.2 ms with 20 and 1.9 ms with 12 (``ocp-hand bench ocp_window``)."""
STALL_AFTER = 5
STALL_RATIO = 0.5
"""The compiled kernel gives up moving its rows onto the touches (the answer unsettled) when,
after :data:`STALL_AFTER` moves, a move is larger than :data:`STALL_RATIO` of the one
before: rows that settle shrink their moves tenfold and more a move once the secant has
two places (measured: 3.8e-5, 1.9e-5, 1.4e-7, 2.9e-10 segment time; 2-5 moves on the
bench's sliding window), and the ones that do not settle swing between places for all
:data:`MAX_MOVES`. Measured on the window: p99 3.0 ms without the rule, 1.8 ms with it;
after 3 moves instead of 5, one more of the tests' 200 random grasps is left unsettled."""
SEARCH_STEP = 1e-4
"""SQP steps (largest change of an unknown) below which each QP searches the splines
for new bound points; above it, the QP uses the working set's candidates only."""

# ---- Touches and the bound search on the splines

TOUCH_TAU_TOL = 1e-11
"""A bound row inside a segment is moved onto its spline's extreme when it is farther from
it than this (segment time)."""
TOUCH_NEWTON = 8
"""Newton steps at most, from a bound row's place to its spline's peak."""
TOUCH_REACH = 0.05
"""The farthest (segment time) a bound row is moved onto an extreme."""
TOUCH_MERGE = 1e-9
"""Bound rows of one joint, order and side closer than this (segment time) are one."""
VIOLATION_SCREEN = 1e-13
"""A segment is searched for a violation only when its Bernstein hull passes a bound by
more than this (scaled units); below it, round-off."""
SAMPLES_PER_SEGMENT = 16
"""Grid on which each segment's extremes are bracketed: the numpy search's candidates
beside the derivative's roots (``_extremes``), the compiled search's starts."""
EXTREME_NEWTON = 40
"""The compiled search (:func:`ocp_hand.ocp.kernel._worst_point`): steps at most of the
ascent from each grid point to the local maximum next to it (a start stops once its step is
below :data:`EXTREME_STEP_TOL`); the start that heads for a dip 0.014 of a segment from a
pinned knot needs eight (``test_worst_point_finds_the_dip_next_to_a_pinned_knot``)."""
EXTREME_HALVINGS = 40
"""The compiled search: halvings at most of an uphill step that lands lower than it
started."""
EXTREME_NUDGES = 24
"""The compiled search: a start stuck where ``side * p`` is not concave looks at 1/2, 1/4,
..., 2^-24 of its step cap each way."""
EXTREME_STEP_TOL = 1e-12
"""The compiled search: a start whose step (segment time) is below this has converged (the
value there is then off by the square of it)."""
ROOT_IMAG_TOL = 1e-4
"""A root of a segment's derivative with an imaginary part up to this (segment time) is taken
as a candidate for the segment's extreme (``_extremes``): a double root (a flat touch, an
inflection) comes out of the eigenvalues as a pair about ``sqrt(eps)`` off the real line."""
ROOT_POLISH = 4
"""Newton steps on the derivative that polish each root candidate (``_extremes``)."""

# ---- Settling bound rows onto their touches (ocp_hand.ocp.touches)

SETTLE_NEWTON_STEPS = 40
"""Newton steps at most, rows leaving the active set included. Measured on the tests' 200
random 3D grasps, both paths of the fast solver (60 settlings of the 400 solves, every one
converged, 27 with a knot's rate held): 2-9 steps on 54, 11-28 on 6."""
SETTLE_STEP_TOL = 1e-13
"""Converged when no unknown (scaled) changes by more than this in a step and no touch
moves by more than :data:`SETTLE_PEAK_TOL`."""
SETTLE_PEAK_TOL = 1e-12
"""Largest move of a touch (scaled time) at convergence."""
SETTLE_MAX_DROPS = 2
"""Rows that may leave the active set (their multipliers negative once settled) per call."""
SETTLE_HALVINGS = 6
"""A Newton step after which a touch has no peak within reach is halved, at most this often."""
SETTLE_AT_KNOT = 1e-3
"""A value touch this close to a knot (a fraction of the segment) is taken at the knot when
the equalities hold the knot's value (:mod:`~ocp_hand.ocp.touches`). Measured on the tests'
200 random 3D grasps: such touches lie 2e-6 to 2e-5 (scaled time) from their knots."""
SETTLE_HELD_SPAN = 1e-8
"""A knot's value row whose part outside the span of the equalities (and of the knot's
other value rows) is below this is held by them (unit rows; the part is about the touch's
distance from the knot where a touch sits next to a held knot)."""
SETTLE_ON_BOUND = 1e-10
"""A knot's value this close to a bound [rad] sits on it (for its rate held at 0, in
:mod:`~ocp_hand.ocp.touches`)."""
SETTLE_SAME_TOUCH = 1e-7
"""Rows of one joint, order and side whose peaks lie closer than this (scaled time) hold
one touch (a cluster the exchange left)."""

# ---- IPOPT (ocp_hand.ocp.ipopt)

IPOPT_ITERATIONS_PER_CAP = 10
"""IPOPT's iteration cap is this times ``max_iter`` (an interior-point iteration is cheaper
and less decisive than an SQP one; the fallback must not give up early)."""
MAX_ROUNDS = 30
"""Exchange rounds before the solve counts as failed."""
IPOPT_SETTLE_FROM = 1e-9
"""An IPOPT exchange that runs out of rounds with its answer's largest bound violation
below this (scaled units) hands that answer to the settling of its touches, which
finishes it where it converges (and checks it as any answer). Measured on the tests' 200
random 3D grasps: 3 ran out of rounds, their violations 2e-12 to 1.4e-11, and each settled."""
DUAL_INF_TOL = 1e-10
"""IPOPT's own test on the unscaled dual infeasibility. Its ``tol`` (1e-12) is on the
dual infeasibility divided by the mean multiplier over 100, so with the fingertip rows'
large multipliers it stopped early, started cold: 7.8e-6 above the optimum in objective and
2.5e-3 deg off in angles on one random grasp of the tests' 200, and 49 of the 191 that both
solvers solve more than 1e-6 deg off the fast solver's answer (which IPOPT confirmed when
started there). At 1e-10: at most 1.2e-5 deg apart (32 grasps over 1e-6 deg) and at most
8.9e-8 above in objective; the 8 grasps IPOPT could not solve within its iteration cap
before are the 8 it cannot solve now."""
ACTIVE_TOL = 1e-9
"""A bound row holds with equality within this (scaled units)."""
CERTIFY_REL = 1e-8
"""A round IPOPT cannot finish (restoration failed, say) keeps its last iterate when that
breaks no bound anywhere (:data:`~ocp_hand.ocp.tolerances.VIOLATION_TOL`), holds the key frames
and costs at most this much more, relative, than the round before (``ipopt._certified``)."""
CERTIFY_TIP_MM = 1e-6
"""... and its key-frame fingertip error is at most this [mm]."""

# ---- What a solve accepts (ocp_hand.ocp.solver.OcpSolver)

KEYFRAME_TOL_MM = 1e-6
"""Largest key-frame fingertip error accepted from a solve [mm]."""
SETTLE_TIE = 1e-8
"""Relative objective rise allowed to an answer settled on its touches
(``OcpSolver._settle``): IPOPT's cluster of rows next to a touch lets the spline past the
bound by up to 1e-12 rad between them, so its objective lies below the touches' (up to
1e-10 relative on the tests' random grasps); a rise beyond the issue's tolerance is
another answer, not this one settled."""
SETTLE_KNOT_MOVE = 1e-5
"""An answer settled with a knot's rate held at 0 on a bound (:mod:`~ocp_hand.ocp.touches`)
may rise by more than :data:`SETTLE_TIE` provided no unknown (scaled) moves farther than
this: the rows the exchange leaves next to such a knot let the spline past its bound by up
to 1e-12 rad, and lean there on a multiplier without bound (1e6 to 1e9), so the answer lies
up to 1.4e-6 (relative) below the settled one on the tests' random 3D grasps, whose
unknowns move by about 1e-6."""
UNSETTLED_TIE = 1e-10
"""Relative objective difference below which two answers of one solve tie
(``_unsettled``)."""

# ---- The compiled path (ocp_hand.ocp.compiled)

MAX_CONDITION = 1e8
"""Largest squared ratio of the Hessian's Cholesky pivots (a lower bound on its condition
number) this path takes: it works in the metric of ``H^-1``. Beyond it the numpy solver
runs (measured: about 1e4 with the default weights)."""

# ---- Sampling (ocp_hand.ocp.solution)

ROUNDOFF_RAD = 1e-12
"""Bound violations up to this [rad] are round-off and are projected away when sampling."""

# ---- Windows of long clips (ocp_hand.ocp.windows)

SEAM_TOL = 1e-7
"""Neighbouring windows' unknowns may disagree by this at most where one hands over to
the next (rad, per scaled time); beyond it the margins did not make the windows the
clip's, and the finger is solved whole. Measured on the 30 s stream above: 1e-13 to
4e-13 on four fingers, 3.7e-8 on one (a bound touched beside the hand-over: the rows
settle on it to the solvers' own tolerance, as two whole solves do); with margins of 24
knots 1e-10 to 5e-10, of 2 knots 3e-2 to 5e-2."""

# ---- objects (ocp_hand.ocp.objects, and the compiled kernel's object rows)

SEARCH_SAMPLES = 24
"""Times searched in each knot interval before the worst is refined."""

REFINE_BELOW_MM = 1.0
"""A bone whose sampled distance to an object is below this in a knot interval has its worst
time there refined (golden section between the samples next to its sampled worst) [mm]."""

TIME_GOLDEN_ITERATIONS = 26
"""Golden-section steps of a bone's worst time between two samples: the bracket (two
sample spacings, 6.7 ms at key frames 80 ms apart) shrinks to 0.618^26 ~ 4e-6 of it, 2.6e-8 s,
where the depth, quadratic at its worst, is off by 4e-11 mm (a four-hundredth of
:data:`OBJECT_ADD_MM`) at a curvature of 1e5 mm/s^2 (measured within 2 mm of the objects
on the shipped object problems' answers: 3.2e3 at most)."""

TIME_TOL_S = 1e-8
"""The compiled search's worst time of a bone, by Brent's method between two samples, is
found to this [s]: there the depth, quadratic at its worst, is off by 5e-12 mm at a
curvature of 1e5 mm/s^2 (see :data:`TIME_GOLDEN_ITERATIONS`)."""

TIME_BRENT_ITERATIONS = 60
"""At most this many steps of Brent's method a worst time (each at least
:data:`TIME_TOL_S`, golden section where the parabola is refused; measured on the
handrail's fingers: 10-13 distances a worst time with the last, against golden section's
31)."""

BESIDE_MIN_S = 1e-6
"""Rows beside a new one are added only this far from it or more [s]: closer, they are the
same row to the solvers (nearly parallel rows, which the fast solver's working set has to
tell apart)."""

TRACK_EPS_S = 1e-4
"""The time step either side of a tracked object row's touch for its distance's second
derivative in time and its gradient's first (central differences) [s]: a thirty-third of
a sample spacing at key frames 80 ms apart, where the differences' truncation (the
distance's fourth derivative times 1e-8 s^2) is far below their round-off."""

TRACK_BRACKETS = 8
"""A tracked object row's touch is searched for in a bracket a sample spacing either side
of it, moved on where the least distance is at its end, at most this many times."""

TRACK_COMPANION_S = 1e-3
"""The compiled exchange's answer gives, beside each object row it holds, rows this far
before and after it [s] (:func:`~ocp_hand.ocp.kernel.grasp._with_companions`). Measured
on two random balls where a bone slides along the ball, IPOPT on the rows alone (from the
object-free start) stops 1e-6 and 1e-5 deg from the fast solver's answer, at a higher
objective; with companions 1e-3 s away, 1.4e-9 and 7.5e-8 deg (at 3e-4 s, 2.1e-6 deg on
the first; at 1e-2 s, 3.7e-8)."""

TRACK_NEWTON_STEPS = 3
"""Newton's steps in time (on the distance's central differences over
:data:`TRACK_EPS_S`) that move a tracked object row onto its touch at each iteration, the
last below :data:`TIME_TOL_S`: smooth in the splines, so that the steps settle as they do
with rows at fixed times (Brent's method, which ends anywhere within its tolerance, takes
the rows that are more than a sample spacing from their touches)."""

TRACK_ITERATIONS = 20
"""SQP iterations of one exchange round with the object rows tracking their touches before
the rows stay where they are (as rows at fixed times, new ones with rows beside them, as
:meth:`~ocp_hand.ocp.objects.ObjectRows.add_beside`): without a line search the tracked
rows' steps can cycle (measured once in 270 of the handrail's sliding-window finger
solves: steps of 4-8e-3 rad in a cycle of four). The shipped problems' rounds take 2-11
iterations, a random ball's up to 15."""

TRACK_MERGE_S = 1e-6
"""Two tracked object rows of one bone and object this close in time [s] follow one touch:
they are one row."""

OBJECT_ADD_MM = 1e-7
"""A bone deeper than this in an object at its worst point gets a row [mm]: a tenth of the
penetration allowed (1e-6 mm). Rows converge on a touch about as the square root of it (a
spline's distance is quadratic at its least), so a smaller one puts rows ever closer and
ever more alike."""

EARLY_SEARCH_STEP_RAD = 1e-6
"""The compiled exchange searches for object rows once a round before its steps have
settled, at the first step below this [rad] with the fingertips on their targets: such a
step moves a bone by 1e-4 mm at most (100 mm from its joint), the Gauss-Newton steps still to
come (about 1e-3 of it each) 1e-7 mm, so the worst points found are those of the settled
answer to well within :data:`OBJECT_ADD_MM` of depth, and their rows come one confirming
iteration sooner. The exchange ends only on a settled answer with none found."""

JOINT_SAME_S = 1e-6
"""Two worst points at one joint (the distal end of one bone, the proximal end of the next)
this close in time [s] are one point."""

ROW_SCALE = 1e-3
"""The fast solver's object rows are in metres (mm times this): their gradients then
have the size of the bound rows' (rad), for the working set's tolerances."""
