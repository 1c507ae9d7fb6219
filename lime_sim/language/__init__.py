"""Language shared by the tasks and the data engine: intent phrasings (:mod:`lime_sim.language.intents`) and the
chat endpoint of a vision-language model (:mod:`lime_sim.language.vlm`).

It sits below :mod:`lime_sim.tasks` (the benchmark and navigation phrase their intents with it, the VLM judge talks
through it) and :mod:`lime_sim.data` (the labellers and the miners use the same phrasings and client).
"""
