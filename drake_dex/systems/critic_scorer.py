"""`CriticScorer`: the Drake system that chooses the grasp and the initial and final hand
poses by the agent critic's sparse value (wraps `drake_dex.scoring`)."""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import Context, LeafSystem, ValueProducer

from drake_dex.learning.networks import TwoHeadCritic
from drake_dex.observation import ShapeEncoder
from drake_dex.planning.grasp import Grasp
from drake_dex.scoring.critic_scoring import (
    ScoreTable,
    default_yaws,
    goal_in_hand,
    hand_poses,
    score_grasps,
)


class CriticScorer(LeafSystem):
    """Scores candidate grasps (and, with move base, final base yaws) and picks the best.

    Input ports:
        candidate_grasps: AbstractValue of list[Grasp].
        X_WO_estimate: AbstractValue of RigidTransform (vision pose estimate).
        R_WG: AbstractValue of RotationMatrix (goal orientation in the world).
    Output ports:
        selected_grasp: AbstractValue of Grasp.
        X_WH_initial: RigidTransform, the grasp's hand pose X_WH(0).
        X_WH_final: RigidTransform, the hand pose after the base yaw, X_WH(tau).
        R_HG: RotationMatrix, the goal in the final hand frame (the policy's goal).
        score_table: AbstractValue of ScoreTable.
    The outputs are cached on the inputs: scoring runs once per new set of inputs.
    """

    def __init__(
        self,
        critic: TwoHeadCritic,
        encoder: ShapeEncoder,
        *,
        move_base: bool = True,
        num_yaws: int = 90,
        max_yaw: float = np.pi / 2,
    ):
        super().__init__()
        self._critic = critic
        self._encoder = encoder
        self._yaws = default_yaws(num_yaws, max_yaw) if move_base else np.zeros(1)
        self.candidate_grasps_input = self.DeclareAbstractInputPort(
            "candidate_grasps",
            AbstractValue.Make([Grasp("", RigidTransform(), np.zeros(12), np.zeros(12), 0.0)]),
        )
        self.X_WO_estimate_input = self.DeclareAbstractInputPort(
            "X_WO_estimate", AbstractValue.Make(RigidTransform())
        )
        self.R_WG_input = self.DeclareAbstractInputPort(
            "R_WG", AbstractValue.Make(RotationMatrix())
        )
        inputs = {
            self.input_port_ticket(p.get_index())
            for p in (self.candidate_grasps_input, self.X_WO_estimate_input, self.R_WG_input)
        }
        self._table_cache = self.DeclareCacheEntry(
            "score_table",
            ValueProducer(
                allocate=lambda: AbstractValue.Make(
                    ScoreTable(np.zeros((1, 1)), np.zeros(1), 0, 0)
                ),
                calc=self._calc_table,
            ),
            prerequisites_of_calc=inputs,
        )
        ticket = {self._table_cache.ticket()}
        self.selected_grasp_output = self.DeclareAbstractOutputPort(
            "selected_grasp",
            lambda: AbstractValue.Make(
                Grasp("", RigidTransform(), np.zeros(12), np.zeros(12), 0.0)
            ),
            self._calc_grasp,
            prerequisites_of_calc=ticket,
        )
        self.X_WH_initial_output = self.DeclareAbstractOutputPort(
            "X_WH_initial",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._poses(c)[0]),
            prerequisites_of_calc=ticket,
        )
        self.X_WH_final_output = self.DeclareAbstractOutputPort(
            "X_WH_final",
            lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._poses(c)[1]),
            prerequisites_of_calc=ticket,
        )
        self.R_HG_output = self.DeclareAbstractOutputPort(
            "R_HG",
            lambda: AbstractValue.Make(RotationMatrix()),
            lambda c, o: o.set_value(goal_in_hand(self._poses(c)[1], self.R_WG_input.Eval(c))),
            prerequisites_of_calc=ticket,
        )
        self.score_table_output = self.DeclareAbstractOutputPort(
            "score_table",
            lambda: AbstractValue.Make(ScoreTable(np.zeros((1, 1)), np.zeros(1), 0, 0)),
            lambda c, o: o.set_value(self._table(c)),
            prerequisites_of_calc=ticket,
        )

    def _calc_table(self, context: Context, value: AbstractValue) -> None:
        table = score_grasps(
            self._critic,
            self._encoder,
            self.candidate_grasps_input.Eval(context),
            self.X_WO_estimate_input.Eval(context),
            self.R_WG_input.Eval(context),
            self._yaws,
        )
        value.set_value(table)

    def _selected(self, context: Context) -> tuple[Grasp, float]:
        table = self._table(context)
        return self.candidate_grasps_input.Eval(context)[table.best_grasp], float(
            table.yaws[table.best_yaw]
        )

    def _table(self, context: Context) -> ScoreTable:
        return self._table_cache.Eval(context)

    def _calc_grasp(self, context: Context, output: AbstractValue) -> None:
        output.set_value(self._selected(context)[0])

    def _poses(self, context: Context) -> tuple[RigidTransform, RigidTransform]:
        grasp, yaw = self._selected(context)
        return hand_poses(grasp, self.X_WO_estimate_input.Eval(context), yaw)
