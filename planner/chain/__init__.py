"""The paper's chain (Verrelst et al., §II-IV, Fig. 8): from the obstacle to a motion.

In the order of Fig. 8: :mod:`~planner.chain.feasibility` (the straddle in double
support, §IV.A) with :mod:`~planner.chain.delta` (the δ_DS table our pattern generator
builds, eq. 4); :mod:`~planner.chain.footholds` (footholds, step times, the ZMP reference);
:mod:`~planner.chain.preview` (Kajita's preview control of the cart-table, §II, eq. 1);
:mod:`~planner.chain.polynomials` (the polynomial fits, eqs. 5-6);
:mod:`~planner.chain.points` (P1/P2, the collision-free intermediate postures, §IV.B);
:mod:`~planner.chain.swing` (the 7th-order ankle polynomials B2 through P1/P2, §IV.B-C);
:mod:`~planner.chain.adapter` (the online collision-free trajectory adapter B3, eqs. 7-9);
:mod:`~planner.chain.crossing` (the foot planner between the loops: B2, eq. 6, B3);
:mod:`~planner.chain.motion` (the motion, its legs, the swings and hip-height profiles);
:mod:`~planner.chain.second_loop` (the second preview loop on ΔZMP, §III);
:mod:`~planner.chain.walking` (plain walking, the pattern generator's own test).
The stages are run in order by :mod:`planner.pipeline.stages`.
"""
