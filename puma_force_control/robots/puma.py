"""PumaModel: the thesis PUMA 560, its analytic kinematics (eqs. 4.7-4.15) over its parameter file.

config/puma560_thesis.yaml is both the thesis tables (from which config/puma560.urdf is generated,
``puma_model_info --write-urdf``) and the model file; the dynamics are Pinocchio's on that URDF.
"""
from puma_force_control.kinematics import PumaKinematics
from puma_force_control.model import load_robot_parameters
from puma_force_control.paths import config_dir
from puma_force_control.robots import RobotSpec, load_spec
from puma_force_control.robots.arm import ArmModel


class PumaModel(ArmModel):
    """The model the thesis' controllers use: closed-form FK, IK and Jacobian (8 IK branches, the
    nearest one), dynamics on the same URDF as the simulator."""

    def __init__(self, spec: RobotSpec = None):
        spec = spec or load_spec("puma560_thesis")
        self.parameters = load_robot_parameters(spec.path)
        self.kinematics = PumaKinematics.from_parameters(self.parameters)
        self.fk = self.kinematics.forward_kinematics
        self.tip_position = self.kinematics.tip_position
        self.jacobian = self.kinematics.jacobian
        self.ik = self.kinematics.inverse_kinematics
        self.ik_all = self.kinematics.inverse_kinematics_all
        super().__init__(spec, config_dir() / spec.urdf)
