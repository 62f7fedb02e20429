"""PyBullet simulation shared by capture and validation: world, objects, scenes, camera, gripper, labels."""
