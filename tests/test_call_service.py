"""conftest.call_service, the tests' one service-call helper: it resends an unanswered request, says what
went unanswered, and destroys the clients it creates. The server is in the test's own node: a coroutine
callback that never returns stands for a response DDS lost."""
import time

import pytest
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import GetParameters
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.task import Future

from conftest import _parameter_service, call_service, get_parameters


def _server(node, name, drop: int):
    """A GetParameters server on `name` that leaves the first `drop` requests unanswered: the requests seen."""
    seen = []

    async def answer(request, response):
        seen.append(list(request.names))
        if len(seen) <= drop:
            await Future()  # never done: no response is sent
        response.values = [ParameterValue() for _ in request.names]
        return response

    # its own reentrant group: a hung callback holds the node's default (exclusive) group, the client's too
    node.create_service(GetParameters, name, answer, callback_group=ReentrantCallbackGroup())
    return seen


def test_an_unanswered_request_is_sent_again_and_the_client_destroyed(ros_node):
    node, _, ex = ros_node
    seen = _server(node, "/svc_test_a/get_parameters", drop=1)
    clients = len(list(node.clients))
    values = get_parameters(node, ex, "svc_test_a", ["x", "y"], timeout=0.5)
    assert len(values) == 2 and seen == [["x", "y"], ["x", "y"]]
    assert len(list(node.clients)) == clients


def test_nothing_answered_names_the_service_tries_and_wait(ros_node):
    node, _, ex = ros_node
    seen = _server(node, "/svc_test_b", drop=99)
    clients = len(list(node.clients))
    t0 = time.monotonic()
    with pytest.raises(AssertionError, match=r"no answer from /svc_test_b in 2 tries of 0\.3 s \([0-9.]+ s of calls, [0-9.]+ s in all\)"):
        call_service(node, ex, GetParameters, "/svc_test_b", GetParameters.Request(names=["x"]), timeout=0.3, tries=2)
    assert time.monotonic() - t0 < 5 and len(seen) == 2
    assert len(list(node.clients)) == clients


def test_no_server_or_a_dead_one(ros_node):
    node, _, ex = ros_node
    with pytest.raises(AssertionError, match=r"no service /svc_test_c: not up within 0\.2 s"):
        call_service(node, ex, GetParameters, "/svc_test_c", GetParameters.Request(), wait=0.2)
    t0 = time.monotonic()
    with pytest.raises(AssertionError, match="no service /svc_test_c: its server's process ended"):
        call_service(node, ex, GetParameters, "/svc_test_c", GetParameters.Request(), wait=30, alive=lambda: False)
    assert time.monotonic() - t0 < 5
    assert list(node.clients) == []


def test_a_given_client_is_reused_and_kept(ros_node):
    node, _, ex = ros_node
    seen = _server(node, "/svc_test_d/get_parameters", drop=0)
    client = node.create_client(GetParameters, "/svc_test_d/get_parameters")
    for _ in range(3):
        get_parameters(node, ex, "/svc_test_d", ["x"], client=client)
    assert len(seen) == 3 and list(node.clients) == [client]


@pytest.mark.parametrize("given, service", [("lip_node", "/lip_node/get_parameters"),
                                            ("/lip_node", "/lip_node/get_parameters"),
                                            ("/lip_node/get_parameters", "/lip_node/get_parameters")])
def test_node_name_or_service(given, service):
    assert _parameter_service(given, "get_parameters") == service
