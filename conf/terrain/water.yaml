# Still water (thesis 5.7, Table 3): the robot floats at the surface and swims; no ground.
# The water model (allibot/physics/water.py) is shared by every simulation backend:
# buoyancy from each link's submerged volume and anisotropic quadratic drag per link.
# Its coefficients' defaults are WaterConfig's there (the robot in its PVC skin); override
# any with terrain.water.<key>=..., e.g. terrain.water.skin=false for the bare robot.
defaults:
  - base_terrain
  - _self_
name: water
friction: 1.0   # unused on water: there is no ground
description: still water, robot in its PVC skin
water: {}
