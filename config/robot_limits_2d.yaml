# The velocity limits of a 2-joint robot (rad/s), given to every node with --params-file beside a task
# that states none: run_pipeline.py --robot external refuses a task without them (nothing would bound
# the speed of what is sent). Put your robot's datasheet joint speeds here, or in the task file.
/**:
  ros__parameters:
    task:
      velocity_max: [6.0, 6.0]
