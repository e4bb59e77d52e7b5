"""`robotd retarget`: a person's motion capture clip (BVH) to a choreography the robot can do.

bvh (reading, checked) → skeleton_map (which joint is which) → person (scaled, in the robot's
ground frame) → contacts (the feet's schedule; flights and slides made stances) → feet (the
robot's foot paths) → preview (ZMP preview control: the CoM ahead of every contact change) →
plan (all tracks) → write (the choreography file) → report (what was given up where).
`segment` checks the clip segment asked for; `clip_source` is the clip for `robotd studio
--mocap` (the studio's `Mocap` interface over the same steps)."""
