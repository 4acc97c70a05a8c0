"""The one home of safeplan's numerical tolerances.

Every module reads its thresholds from :data:`TOL`; no stray literals elsewhere.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOL", "Tolerances"]


@dataclass(frozen=True)
class Tolerances:
    """Numerical thresholds used across safeplan.

    Attributes:
        zero: generic "numerically zero" for unit-scale quantities.
        axis_pole: below this ``|n x z|`` the tilt axes switch from z to x.
        unit: relative deviation from 1 accepted before a vector is renormalised.
        null_space: relative singular-value threshold for the null space of A.
        lp_feasibility: primal feasibility slack accepted from the LP solver.
        contains: slack in ``A x <= b + contains`` for membership tests.
        euler_singular: ``|sin(theta)|`` below which Euler ZYZ is called singular.
        euler_warn: ``|sin(theta)|`` below which Euler ZYZ is called ill-conditioned.
        projection: convergence of the Appendix IV projection (step / length scale).
        projection_iters: iteration cap of the Appendix IV projection.
        nominal_iters: iteration cap of the nonlinear least-squares refinement.
        vertex_round: decimals kept when deduplicating polytope vertices.
        max_vertex_rows: above this many rows, vertices are not enumerated (LPs instead).
        kernel_contact_m: with the compiled planning kernels, a pair whose GJK distance
            lower bound is at most this is in contact (a state check): FCL's own test
            counts touching as contact; this adds a nanometre, the certifier's default
            distance slack.
        kernel_gjk_gap: the kernels' GJK stops once its upper and lower distance bounds
            are within this fraction of the upper one (the lower bound holds at any stop;
            this only sets how tight it is).
        lp_full_rows: above this many rows, the polytope's LPs are solved by row
            generation on a working set of rows (``adapters.highs_.RowGenerationLP``:
            the same optimum, HiGHS holding a few thousand rows instead of millions).
        row_block: rows per block of the row-wise passes over large row tables (the
            guaranteed polytope's widening, unit rows and reach tests): their
            temporaries stay at a few MB whatever the number of rows, and the numbers
            are those of the unblocked pass (``pose.polytope.row_blocks``).
        rotation: deviation of ``R^T R`` from identity accepted in a given rotation matrix.
        world_frame: deviation from the identity (entries, m and unitless) up to which a
            robot frame fixed to the world counts as the world frame itself.
        enclosure_round: relative pad for floating-point rounding of the guaranteed walls.
        enclosure_floor: smallest relative trust-region half-width.
        enclosure_iters: iteration cap of the trust-region search.
        enclosure_max_rotation: largest trust-region rotation (rad) before giving up.
        enclosure_strict: how far strictly inside its trust region the polytope must lie.
        enclosure_shrink: margin kept when the trust region is shrunk onto the polytope.
        enclosure_converged: relative shrink below which the search stops.
        enclosure_first_accept: the same for the first trust region, which is built a
            few per cent above the first-order polytope's extents.
        enclosure_fit: margin added to the polytope's extents when the trust region grows.
        enclosure_clip: how far past the trust region (in its half-widths) the
            polytope's extents are measured.
        enclosure_prune: relative slack kept when rows that cannot reach a box are
            dropped from the LPs over it (a row is kept unless it clears the box by
            more than this).
        enclosure_vertex_pad: relative pad of first-order extents read from the
            polytope's vertices (qhull rounding).
        symmetry_free: largest part of a free pose direction (unit, local chart) off
            the object shape's own symmetries for it to count as one of them.
        symmetry_pin: half-width (chart units) of the slab that pins a free direction
            which only turns the shape onto itself (margins over it hold for all).
        max_coordinate_m: largest |coordinate| of a point or position read from a file.
        max_size_m: largest size, radius or length of a shape (FCL misbehaves beyond).
        min_size_m: smallest size, radius or length of a shape.
        min_bound: smallest error bound (metres or radians).
        max_bound_m: largest position error bound.
        max_bound_rad: largest tilt error bound.
        max_joint_value: largest |joint value| in a task or motion request.
        max_link_scale: largest MoveIt ``link_scale`` factor (a link scaled beyond this
            is a unit mistake, not a safety margin).
        max_time_limit_s: largest planning time limit.
        max_seed: largest planner seed (OMPL takes 32-bit seeds).
        max_demo_samples: most object poses in the demo's Monte Carlo re-check.
        max_features: most sensed features in one scenario.
        diagnosis_min_set: a conflict is explained by removing at most
            ``max(diagnosis_min_set, diagnosis_fraction * features)`` features
            (safeplan/pose/diagnosis.py); beyond that none is named.
        diagnosis_fraction: see ``diagnosis_min_set``.
        diagnosis_probes: most re-runs of the pose pipeline one diagnosis may spend.
        diagnosis_time_s: wall-clock budget of one diagnosis (checked between re-runs).
        diagnosis_violation: elastic-fit violation (in bounds) above which a feature
            counts as violated.
        diagnosis_gross: elastic-fit violation (in bounds) above which features are
            removed together, and re-inserting a removed one is not tried.
        diagnosis_named: most features named in a diagnosis message.
        max_scene_parts: most obstacles or shapes in one scene.
        max_name_chars: longest feature name (names appear in messages).
        max_swept_object_vertices: hull vertices of the object above which its swept
            hull is built from a containing polytope of half as many supporting planes
            (``geometry.circumscribe.circumscribed_vertices``; conservative, 0.16 % of the
            radius looser on a sphere): the swept cloud has one point per object vertex
            and pose-polytope vertex.
        max_grown_vertices: hull vertices of a mesh above which ``Mesh.grown`` (the
            padding inflation) first replaces the hull by a containing polytope, as for
            ``max_swept_object_vertices``: each vertex carries 42 points of the pad ball.
        max_mesh_vertices: most vertices of one mesh.
        max_file_bytes: largest input file.
        max_nesting: deepest nesting of lists and mappings in an input document.
        max_document_nodes: most values (after YAML aliases) in one input document:
            ``max_features`` features of up to 50 values each (a box-contact feature
            has about 25).
        tilt_bound_warn_rad: tilt bound above which a warning asks whether degrees were meant.
        decomposition_time_s: wall-clock limit of one convex decomposition (coacd, in a
            child process); past it the mesh's convex hull is used.
        decomposition_memory_bytes: address-space limit of that child process.
        cone_sides: sides K of the regular polygon that stands for a cone or disk bound
            (one number for two sense variables) in the polytope: K / 2 slab pairs,
            radius over-approximated by ``1 / cos(pi / K)`` (1.035 at K = 12). Measured
            (docs/theory.md "Cone, disk and ball bounds"): against K = 64, demo margins
            are 1.6 % (K = 8), 0.4 % (K = 12), 0.1 % (K = 16) larger on average; K = 12
            costs 25 % more rows and about 16 % more build time than K = 8 at 1000
            features, and nothing measurable at 10 to 100.
        bound_axis_parallel: smallest ``|axis x n|`` (sines) of a ``tilt_axis`` or
            ``offset_axis`` against the sensed (or, point-only edges, nominal) direction.
        tiny: floor of a divisor that may be exactly zero (``x / max(s, tiny)``); far
            below any meaningful value, it only keeps a 0 / 0 from becoming NaN.
        lp_solver_feasibility: primal and dual feasibility tolerance HiGHS is run with
            (safeplan/adapters/highs_.py). Tighter than ``lp_feasibility`` on purpose:
            that is the slack safeplan accepts when it reads an answer; the solver
            must stay inside it (HiGHS's default 1e-7 is too loose for pose-space
            numbers of about 1e-3).
        series_angle: rotation angle (rad) below which ``exp_so3`` and ``log_so3`` use
            their Taylor series (safeplan/pose/rotations.py).
        jacobian_series_angle: the same for the inverse left Jacobian of SO(3), whose
            closed form loses digits sooner (``1 / th^2`` minus a near-equal term).
        log_near_pi: within this (rad) of pi ``log_so3`` takes the axis from the
            symmetric part of ``R`` (the antisymmetric part vanishes at pi).
        rowgen_slack: violation (relative to ``1 + |b|``, rows of unit norm) accepted
            outside the row subset of the enclosure's row-generation LPs
            (safeplan/pose/enclosure.py).
        rowgen_min_norm: rows shorter than this (relative to the longest) send the
            enclosure's LPs to the full row set.
        nominal_fd_step: finite-difference step (chart units: m, rad) of the residual
            Jacobian in the nominal-pose refinement (safeplan/pose/nominal.py).
        nominal_rank: relative singular value below which a direction of the residual
            Jacobian counts as free (not fixed by the data).
        nominal_rcond: ``rcond`` of the Gauss-Newton least-squares step, columns scaled
            to compare rotations as ``length_scale * rad``: weaker directions (free
            ones, up to the forward differences' error) take no step.
        nominal_min_step: smallest line-search fraction of a Gauss-Newton step tried.
        nominal_gain: relative cost decrease below which the refinement stops.
        nominal_step: chart step (m, rad) below which the refinement stops.
        appendix3_parallel: relative ``|d1 x d2|`` below which a pair of differences
            ``m - n`` counts as parallel in the appendix3 rotation (the pair is skipped).
        appendix3_on_axis: a model point closer than this (m) to a pair's rotation axis
            gives no angle; the pair's other point is used.
        sampling_inset: how far inside its constraints (in bounds) the extreme-pose
            search keeps SLSQP, which may end a rounding step outside them
            (safeplan/pose/sampling.py).
        sampling_ftol: SLSQP's ``ftol`` in the extreme-pose search (objective O(1)).
        sampling_scale_m: search unit of a position axis whose first-order extent
            is not finite.
        sampling_scale_rad: the same for a rotation axis.
        symmetry_slice: largest ``|F (x - x_nom)|`` (chart units) left when a consistent
            pose is moved by the shape's own symmetry onto the slice orthogonal to
            the free directions ``F`` (safeplan/pose/sampling.py).
        export_grid_m: spacing of the grid exported mesh vertices are snapped to
            (``safeplan inflate``, safeplan/margins/export.py): ``2**-20`` m (0.95 um),
            exact in float32 (STL, PLY, glTF) below 16 m, and distinct vertices stay
            distinct at OBJ's 8 decimals, so files hold the vertices reported.
        export_guard_m: least outward shift (m) of every face of an exported convex
            piece beyond the snapping, so that OBJ's 8 decimals never cut into it.
        export_guard_rel: the same relative to the piece's largest coordinate (float32
            rounding of coordinates beyond 16 m).
        view_step_rad: largest joint change between two frames of a view's animation
            (the closest approach is searched on these frames too).
        view_max_frames: most frames of a view's animation (a longer path is stepped
            more coarsely): 300 frames are 10 s at 30 frames per second.
        view_marker_m: radius of the small balls marking points in a view (sensed
            points, the closest approach's witness points).
        view_min_cone_deg: smallest half-angle a tilt bound's cone is drawn with (a
            0.5 degree cone would not be seen); the true bound is in its label.
        view_refine_frames: frames of lowest clearance around which a view searches
            the closest approach more finely.
        view_refine_steps: sub-steps of that finer search on each neighbouring segment.
        view_visual_triangles: most triangles of a robot's visual meshes in one view;
            more are merged by vertex clustering on a grid coarse enough (the Panda's
            135k triangles would make the page 5 MB).
        view_visual_cell_m: finest grid of that clustering, metres.
        fk_batch_m: largest difference (m, and per rotation entry) accepted between
            the planner's vectorised forward kinematics and Pinocchio's on the
            configurations it is checked against (else Pinocchio is used for batches).
    """

    zero: float = 1e-12
    axis_pole: float = 1e-6
    unit: float = 1e-9
    null_space: float = 1e-9
    lp_feasibility: float = 1e-9
    contains: float = 1e-9
    euler_singular: float = 1e-9
    euler_warn: float = 0.05
    projection: float = 1e-10
    projection_iters: int = 20
    nominal_iters: int = 30
    vertex_round: int = 10
    max_vertex_rows: int = 20000
    lp_full_rows: int = 5000
    kernel_contact_m: float = 1e-9
    kernel_gjk_gap: float = 1e-6
    row_block: int = 16384
    rotation: float = 1e-6
    world_frame: float = 1e-9
    enclosure_round: float = 1e-12
    enclosure_floor: float = 1e-12
    enclosure_iters: int = 30
    enclosure_max_rotation: float = 1.0
    enclosure_strict: float = 1e-6
    enclosure_shrink: float = 1e-3
    enclosure_converged: float = 2.5e-2
    enclosure_first_accept: float = 6e-2
    enclosure_fit: float = 0.05
    enclosure_clip: float = 4.0
    enclosure_prune: float = 1e-9
    symmetry_free: float = 1e-6
    symmetry_pin: float = 1e-6
    enclosure_vertex_pad: float = 1e-6
    max_coordinate_m: float = 1e4
    max_size_m: float = 1e3
    min_size_m: float = 1e-6
    min_bound: float = 1e-12
    max_bound_m: float = 1.0
    max_bound_rad: float = 3.141592653589793
    max_joint_value: float = 1e3
    max_link_scale: float = 100.0
    max_time_limit_s: float = 86400.0
    max_seed: int = 4294967295
    max_demo_samples: int = 10_000
    max_features: int = 100_000
    diagnosis_min_set: int = 5
    diagnosis_fraction: float = 0.05
    diagnosis_probes: int = 24
    diagnosis_time_s: float = 30.0
    diagnosis_violation: float = 1e-6
    diagnosis_gross: float = 1.0
    diagnosis_named: int = 5
    max_scene_parts: int = 10_000
    max_name_chars: int = 200
    max_swept_object_vertices: int = 8000
    max_grown_vertices: int = 100_000
    max_mesh_vertices: int = 1_000_000
    max_file_bytes: int = 100_000_000
    max_nesting: int = 100
    max_document_nodes: int = 5_000_000
    tilt_bound_warn_rad: float = 0.35
    decomposition_time_s: float = 10.0
    decomposition_memory_bytes: int = 2**30
    cone_sides: int = 12
    bound_axis_parallel: float = 1e-3
    tiny: float = 1e-300
    lp_solver_feasibility: float = 1e-10
    series_angle: float = 1e-8
    jacobian_series_angle: float = 1e-6
    log_near_pi: float = 1e-4
    rowgen_slack: float = 1e-12
    rowgen_min_norm: float = 1e-6
    nominal_fd_step: float = 1e-7
    nominal_rank: float = 1e-8
    nominal_rcond: float = 1e-6
    nominal_min_step: float = 1e-4
    nominal_gain: float = 1e-14
    nominal_step: float = 1e-13
    appendix3_parallel: float = 1e-3
    appendix3_on_axis: float = 1e-9
    sampling_inset: float = 1e-7
    sampling_ftol: float = 1e-12
    sampling_scale_m: float = 1e-3
    sampling_scale_rad: float = 1e-2
    symmetry_slice: float = 1e-12
    export_grid_m: float = 2.0**-20
    export_guard_m: float = 1e-7
    export_guard_rel: float = 2.0**-21
    view_step_rad: float = 0.03
    view_max_frames: int = 300
    view_marker_m: float = 0.003
    view_min_cone_deg: float = 4.0
    view_refine_frames: int = 3
    view_refine_steps: int = 12
    view_visual_triangles: int = 40_000
    view_visual_cell_m: float = 0.002
    fk_batch_m: float = 1e-10


TOL = Tolerances()
