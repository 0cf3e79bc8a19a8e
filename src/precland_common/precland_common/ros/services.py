"""Call a ROS 2 service and survive the answer DDS can lose.

Fast DDS can report a service ready (``Client.service_is_ready()``) before the *server* has
matched this client's response reader; the server then waits 100 ms for the match and drops the
response (ros2/rmw_fastrtps#390, #467), and the call never completes. It is rare on an idle
machine and was seen in CI: a ``get_parameters`` call of a test got no answer in 30 s. The cure
is the client's: resend after an answer timeout. That is right only for a request that may be
carried out twice (a parameter get or set); for one that changes state, the caller says how to
tell whether a request whose answer was lost was carried out (``took_effect``), and it is
resent only when it was not.
"""

from __future__ import annotations

from collections.abc import Callable

# ``wait(predicate, timeout_s) -> bool``: spin the caller's executor until predicate() or timeout.
Wait = Callable[[Callable[[], bool], float], bool]


class ServiceCallError(RuntimeError):
    pass


def call_service(client, request, wait: Wait, *, ready_timeout_s: float = 30.0,
                 answer_timeout_s: float = 5.0, attempts: int = 6,
                 took_effect: Callable[[], bool] | None = None):
    """The response of ``client`` to ``request``, sent up to ``attempts`` times.

    ``took_effect`` (None: the request is idempotent and simply resent) is asked after an
    unanswered attempt; when true the lost answer's request was carried out and None is returned.
    Raises :class:`ServiceCallError` naming the service when it is not available or never answers.
    """
    for _ in range(attempts):
        if not wait(client.service_is_ready, ready_timeout_s):
            raise ServiceCallError(f"service {client.srv_name} not available after {ready_timeout_s} s")
        future = client.call_async(request)
        if wait(future.done, answer_timeout_s):
            return future.result()
        client.remove_pending_request(future)
        if took_effect is not None and took_effect():
            return None
    raise ServiceCallError(f"no answer from {client.srv_name} to {attempts} requests "
                           f"({answer_timeout_s} s each)")
