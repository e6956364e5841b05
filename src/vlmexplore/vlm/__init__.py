"""VLM frontier selection (paper Section III-C): prompt, providers, chat session, reply parsing.

- :mod:`.chat`: the provider-neutral chat (turns of text and PNG parts, replies, typed errors);
- :mod:`.prompt`: the paper's prompt parts in the paper's order;
- :mod:`.parse`: reading the chosen number off the reply;
- :mod:`.providers`: Gemini, OpenAI-compatible, Anthropic (each through its vendor SDK) and replay;
- :mod:`.session`: one persistent chat per episode with timeouts, retries, image pruning, context
  resets, records;
- :mod:`.counts`: every count of requests and decisions, in one place;
- :mod:`.preflight` and :mod:`.vision`: the checks before a run (the server, the model, whether it
  reads images).

The selector that uses them is :mod:`vlmexplore.selectors.vlm`.
"""
