"""A policy server and a thin client: any registered policy over a websocket (msgpack + raw numpy arrays).

``lime-sim serve --policy lime@CKPT --port 8765`` serves a policy (:mod:`lime_sim.serve.server`);
``--policy remote@HOST:PORT`` makes any command use it (:mod:`lime_sim.serve.client`), with results
equal to a local call bit for bit. The wire format is :mod:`lime_sim.serve.wire`. Importing this
package imports neither websockets nor msgpack (the optional extra ``[serve]``) nor torch.
"""

from lime_sim.serve.client import PolicyClient, RemotePolicy, RemotePolicyConfig, RemotePolicyError

__all__ = ["PolicyClient", "RemotePolicy", "RemotePolicyConfig", "RemotePolicyError"]
