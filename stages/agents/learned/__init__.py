"""The learned agents: LSTM-L and VLN-BERT-L, their inputs, imitation data, training and checkpoints.

``mtrack train-agent`` (stages.agents.learned.train) writes an agent folder; ``mtrack evaluate
--agent lstm|vlnbert --checkpoint FOLDER`` drives it through the runner like any other agent.
"""
