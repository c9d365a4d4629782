"""The vision pose estimate as a Drake system (paper section IV-B): FPFH + RANSAC, then ICP."""

from dataclasses import dataclass

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.perception import PointCloud
from pydrake.systems.framework import Context, LeafSystem, ValueProducer

from drake_dex.objects import ObjectSpec
from drake_dex.perception.registration import (
    ModelCloud,
    RegistrationConfig,
    RegistrationResult,
    register,
)


@dataclass
class EstimateStatus:
    """Whether `X_WO_estimate` may be used, and if not, why."""

    ok: bool = False
    reason: str = "no estimate yet"
    num_points: int = 0  # observed object points the estimate was computed from
    coverage: float = 0.0  # fraction of the model surface in view that was observed


class PoseEstimator(LeafSystem):
    """Estimates the pose of a known object from its cropped point cloud.

    The estimate is computed on demand, once per change of the inputs (a cache entry), so a
    diagram that evaluates all four outputs registers the cloud only once. A failed estimate
    (too few points, a poor fit: see `register`) keeps its best pose on `X_WO_estimate` but
    reports `status.ok = False`; consumers must check `status`.

    Input ports:
        cloud_W: the object's PointCloud in the world frame, with normals turned toward the
            camera (`ObjectCloudCropper.object_cloud_W`).
        X_WC: the camera pose (RigidTransform); optional, enables the coverage check.
    Output ports:
        X_WO_estimate: the estimated object pose (RigidTransform).
        fitness: fraction of the observed points the model explains (1).
        inlier_rmse: RMS distance of those points to the model surface [m] (1).
        status: an `EstimateStatus`.
    """

    def __init__(
        self,
        spec: ObjectSpec,
        config: RegistrationConfig | None = None,
        *,
        table_height: float | None = 0.0,
    ):
        """
        Args:
            spec: The object to look for.
            config: Registration parameters and acceptance checks.
            table_height: World z of the table top the object rests on (None: not on a
                known plane; disables the penetration check).
        """
        super().__init__()
        config = config or RegistrationConfig()
        self._model = ModelCloud(spec.mesh(), config)
        self._config = config
        self._table_height = table_height
        self.cloud_W_input = self.DeclareAbstractInputPort(
            "cloud_W", AbstractValue.Make(PointCloud())
        )
        self.X_WC_input = self.DeclareAbstractInputPort(
            "X_WC", AbstractValue.Make(RigidTransform())
        )
        empty = RegistrationResult(RigidTransform(), 0.0, np.inf, 0.0, 0.0, False, "", 0.0)
        self._estimate = self.DeclareCacheEntry(
            "registration result",
            ValueProducer(allocate=AbstractValue.Make(empty).Clone, calc=self._calc_estimate),
            {self.all_input_ports_ticket()},
        )
        prerequisites = {self._estimate.ticket()}
        self.X_WO_estimate_output = self.DeclareAbstractOutputPort(
            "X_WO_estimate",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._result(c).X_WO_hat),
            prerequisites_of_calc=prerequisites,
        )
        self.fitness_output = self.DeclareVectorOutputPort(
            "fitness",
            1,
            lambda c, o: o.SetAtIndex(0, self._result(c).fitness),
            prerequisites_of_calc=prerequisites,
        )
        self.inlier_rmse_output = self.DeclareVectorOutputPort(
            "inlier_rmse",
            1,
            lambda c, o: o.SetAtIndex(0, self._result(c).inlier_rmse),
            prerequisites_of_calc=prerequisites,
        )
        self.status_output = self.DeclareAbstractOutputPort(
            "status",
            lambda: AbstractValue.Make(EstimateStatus()),
            self._calc_status,
            prerequisites_of_calc={self._estimate.ticket(), self.cloud_W_input.ticket()},
        )

    def _result(self, context: Context) -> RegistrationResult:
        return self._estimate.Eval(context)

    def _calc_estimate(self, context: Context, value: AbstractValue) -> None:
        cloud = self.cloud_W_input.Eval(context)
        if cloud.size() > 0 and not cloud.has_normals():
            raise ValueError(
                "PoseEstimator: cloud_W has no normals; feed it through ObjectCloudCropper"
            )
        points = cloud.xyzs().T.astype(float)
        normals = cloud.normals().T.astype(float) if cloud.has_normals() else np.zeros((0, 3))
        p_WC = (
            self.X_WC_input.Eval(context).translation()
            if self.X_WC_input.HasValue(context)
            else None
        )
        result = register(
            self._model,
            points,
            normals,
            self._config,
            p_WC=p_WC,
            table_height=self._table_height,
        )
        value.set_value(result)

    def _calc_status(self, context: Context, output: AbstractValue) -> None:
        result = self._result(context)
        num_points = self.cloud_W_input.Eval(context).size()
        output.set_value(EstimateStatus(result.status, result.reason, num_points, result.coverage))
