# Configuration of the golden bags (a ROS 2 parameter file: --params-file for the node,
# --config for the command line). Constant mesh stiffness so that the steady DTE has the
# closed form -T/(2R) (1/k_pp + 1/k_rp) of MODEL.md; zero initial torque so the bags
# start at rest in the preloaded state; 200 Hz outputs to keep the bags small.
/**:
  ros__parameters:
    stiffness:
      pinion_pinion:
        model: constant
      rack_pinion:
        model: constant
    integrator:
      time_step: 5.0e-6  # pinned: the golden bags do not follow the default step
    input:
      torque: 0.0
    node:
      publish_rate: 200.0
      real_time_factor: 1.0
      status_period: 0.0
