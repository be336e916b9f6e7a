"""driveline_estimator as a managed (lifecycle) node, for HIL benches.

The same ``Wiring`` as the plain node, driven by the lifecycle's transitions (through the
standard services ``<node>/change_state``, ``<node>/get_state``, ...):

- configure: parameters and vehicle config validated, kernels compiled, publishers
  (lifecycle publishers), the ``~/reset_metrics`` service and paused timers created (the
  service answers success false unless active); a bad value fails the transition with
  one log line and the node stays unconfigured;
- activate: a fresh session (model, counters, a new bag) and the input, served on a thread
  of its own;
- deactivate: input stopped and joined, pending samples stepped, the bag finalised;
- cleanup: everything configure created destroyed; shutdown and on_error: all of it.

Threads: the main thread spins rclpy's executor (lifecycle services, parameters, timers,
/clock) in every state, the input thread exists only while active; every callback holds
the wiring's lock. SIGINT/SIGTERM in any state: the bag (if one is open) finalised, exit 0.
After the shutdown transition the process exits by itself, once the reply is out.
"""

from __future__ import annotations

import gc
import time
from typing import Any

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter

from .. import interrupt
from . import runtime
from .direct import POLL_S, RCLError
from .wiring import NAME, Wiring, declare_parameters

SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
#: transition ids by name, for the log (configure, activate, ...)
TRANSITIONS = {getattr(Transition, k): k.removeprefix("TRANSITION_").lower()
               for k in dir(Transition) if k.startswith("TRANSITION_") and k.isupper()}
#: after the shutdown transition the process serves this long more, so that the reply to
#: change_state (and get_state's "finalized") reach the orchestrator before it goes (s)
LINGER_S = 1.0


class ManagedDrivelineEstimator(LifecycleNode):
    """The estimator as a lifecycle node; starts unconfigured."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NAME, **kwargs)
        # every parameter writable while unconfigured (a bench sets them, then configures);
        # a bad value given at start is reported when configure is asked for, not fatal here
        self._bad = declare_parameters(self, strict=False, read_only=False)
        self.wiring = Wiring(self, lifecycle=True, threaded_input=True)
        self.finalized_at: float | None = None
        self.add_on_set_parameters_callback(self._on_set)
        self._guard_change_state()
        self.get_logger().info(f"ready: managed, unconfigured (lifecycle services under "
                               f"{self.get_fully_qualified_name()}/)")

    def _guard_change_state(self) -> None:
        """rclpy 7.1.6 raises from the change_state service on a transition the current
        state does not have (activate while unconfigured): the caller gets no reply and the
        exception ends the spin. Refused with success = false instead, as rclcpp does."""
        service = self._service_change_state
        serve = service.callback

        def change_state(req: ChangeState.Request, resp: ChangeState.Response) -> ChangeState.Response:
            try:
                return serve(req, resp)
            except RCLError:
                t = req.transition
                name = t.label or TRANSITIONS.get(t.id, str(t.id))
                self.get_logger().warning(f"change_state refused: {name} is not available in state "
                                          f"{self._state_machine.current_state[1]}")
                resp.success = False
                return resp

        service.callback = change_state

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        result = self.wiring.on_set(params, structural_fixed=self.wiring.settings is not None)
        if result.successful:
            for p in params:
                self._bad.pop(p.name, None)
        return result

    def _fail(self, stage: str, why: str) -> TransitionCallbackReturn:
        self.get_logger().error(f"{stage} failed: {why}")
        return FAILURE

    # --- transitions ------------------------------------------------------------------------
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._bad:
            return self._fail("configure", next(iter(self._bad.values())))
        try:
            s = self.wiring.configure()
        except ValueError as exc:  # a bad parameter or vehicle config: one line
            self.wiring.cleanup()
            return self._fail("configure", str(exc))
        except Exception as exc:  # anything else: one line too, still unconfigured
            self.wiring.cleanup()
            return self._fail("configure", repr(exc))
        gc.collect()
        gc.freeze()  # start-up objects out of the collector's way: fewer long pauses later
        self.get_logger().info(f"configured: {s.mode}, model {s.model}, vehicle {self._p('config')}")
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        try:
            session = self.wiring.activate()
        except Exception as exc:  # e.g. the recording folder cannot be made
            self.wiring.deactivate()
            return self._fail("activate", str(exc))
        super().on_activate(state)  # the lifecycle publishers publish from now on
        bag = session.writer.dir if session.writer is not None else "off"
        topic = self.wiring.direct.topic_name if self.wiring.direct is not None else "?"
        self.get_logger().info(f"active: input {topic}, recording {bag}")
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.wiring.deactivate()  # publishes what was pending: before the publishers go quiet
        super().on_deactivate(state)
        self.get_logger().info("inactive")
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.wiring.cleanup()
        self.get_logger().info("unconfigured")
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.release()
        self.finalized_at = time.monotonic()
        self.get_logger().info("finalized")
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        # a transition raised: release everything and go back to unconfigured
        self.get_logger().error(f"error in a transition from {state.label}: releasing everything")
        self.release()
        return SUCCESS

    def release(self) -> None:
        """Input stopped, bag finalised, everything destroyed: from any state."""
        if self.wiring.direct is not None or self.wiring.session is not None:
            self.wiring.deactivate()
            super().on_deactivate(LifecycleState(label="active", state_id=3))
        self.wiring.cleanup()

    def _p(self, name: str) -> Any:
        return self.get_parameter(name).value


def main(args: list[str] | None = None) -> int:
    """Entry point: ``powertrain-sim node --managed [--ros-args ...]``,
    ``ros2 run powertrain_sim_ros driveline_estimator_managed``.

    The main thread serves the executor until a signal or the shutdown transition; then the
    input (if active) is stopped and joined, the bag finalised, the node destroyed."""
    try:
        runtime.init(args)
    except Exception as exc:  # rclpy reports bad --ros-args as RCLError
        print(f"{NAME}: error: {str(exc).splitlines()[0]}")
        return 2
    node = None
    executor = None
    try:
        node = ManagedDrivelineEstimator()
        executor = SingleThreadedExecutor(context=node.context)
        executor.add_node(node)
        # spin_once with a timeout, not spin(): the flag is looked at every POLL_S, and
        # rclpy 7.1.6's Executor.shutdown must not meet a thread inside spin()
        while node.context.ok() and not interrupt.requested():
            if node.finalized_at is not None and time.monotonic() - node.finalized_at > LINGER_S:
                break
            executor.spin_once(timeout_sec=POLL_S)
    finally:
        if node is not None:
            node.release()
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        runtime.shutdown()
    return 0

