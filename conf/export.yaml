# `esk dataset export format=chat RUN_DIR... out=DIR`: traces -> chat-format JSONL per component (learning/agentic/chat.py).
runs: []                                    # run or sweep dirs (positional arguments land here)
out: null                                   # the output dir
format: chat
components: [scheduler, verifier, planner]
teachers: [rule]                            # whose scheduler decisions become rows
hydra:
  job: {name: esk-export, chdir: false}
