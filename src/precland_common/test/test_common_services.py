"""call_service: what it does when DDS loses an answer (a fake client; no DDS needed)."""

import pytest
from precland_common.ros.services import ServiceCallError, call_service


class Future:
    def __init__(self, answered: bool, request):
        self.answered, self.request = answered, request

    def done(self):
        return self.answered

    def result(self):
        return ("reply to", self.request)


class FakeClient:
    """Answers requests number ``answered`` (1-based); the others' answers are lost."""

    srv_name = "/node/some_service"

    def __init__(self, answered=(), ready=True):
        self.answered, self.ready = set(answered), ready
        self.sent, self.forgotten = 0, []

    def service_is_ready(self):
        return self.ready

    def call_async(self, request):
        self.sent += 1
        return Future(self.sent in self.answered, request)

    def remove_pending_request(self, future):
        self.forgotten.append(future)


def wait(predicate, timeout_s):
    return predicate()


def test_an_answered_request_is_sent_once():
    client = FakeClient(answered={1})
    assert call_service(client, "req", wait) == ("reply to", "req")
    assert client.sent == 1 and client.forgotten == []


def test_an_idempotent_request_is_resent_until_answered_and_the_lost_ones_are_forgotten():
    client = FakeClient(answered={3})
    assert call_service(client, "req", wait) == ("reply to", "req")
    assert client.sent == 3 and len(client.forgotten) == 2


def test_a_request_that_took_effect_is_not_resent():
    client = FakeClient(answered={2})
    assert call_service(client, "req", wait, took_effect=lambda: True) is None
    assert client.sent == 1


def test_a_request_that_did_not_take_effect_is_resent():
    client = FakeClient(answered={2})
    assert call_service(client, "req", wait, took_effect=lambda: False) == ("reply to", "req")
    assert client.sent == 2


def test_no_answer_to_any_attempt_raises_naming_the_service():
    client = FakeClient()
    with pytest.raises(ServiceCallError, match="no answer from /node/some_service to 3 requests"):
        call_service(client, "req", wait, attempts=3)
    assert client.sent == 3


def test_a_service_that_never_appears_raises_naming_it():
    with pytest.raises(ServiceCallError, match="/node/some_service not available"):
        call_service(FakeClient(ready=False), "req", wait, ready_timeout_s=0.1)
