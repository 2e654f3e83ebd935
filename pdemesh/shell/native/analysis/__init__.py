"""The analyses of the native shell, over the elements, material and algebra beside them.

discretisation  Discretisation: elements, free dofs, assembler and layered section of a
                model, built in one place for every analysis
platens         rigid platens as the reduction u = T q + lam g (travel or force control)
linearproblem   LinearShellProblem: the small-displacement elasto-plastic shell as a path
                problem (residual, tangent, update, commit)
static          solve_native (small displacements): one direct solve, or load control of
                the LinearShellProblem
iteration       the one Newton iteration of every driver: the loop, its tests, the
                fixed-load correction
loadcontrol     the increment controller of load control (either geometry), newton at a
                fixed load, and solve_nonlinear
rotations       finite rotations: quaternions, pseudo-vectors, the H matrix and its derivative
corotational    EICR kinematics of the facet: corotated frames, deformational dofs, the
                consistent tangent
nonlinear       NonlinearProblem: the large-rotation equations of a model
pathfollow      arc-length path following over any residual (PathProblem, arc_length)
arcstep         one arc of the follower: predictor, bordered corrector, landing
linearpath      solve_arc_length (either geometry)
prebuckling     the linear pre-buckling state, a base design's stiffness for its FD probes,
                their Rayleigh-Ritz factors
buckling        linear buckling by shift-invert Lanczos

Nothing is imported here: import the modules themselves.
"""
