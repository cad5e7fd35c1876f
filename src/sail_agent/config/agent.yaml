# agent_node parameters (the defaults); use with --ros-args --params-file agent.yaml
# The turn rate, target reward and targets per round come from /world_description. The learner's preset
# (sail_agent PRESETS) gives demo_loss, learning_rate, takeover, td_weight and train_every_steps: a value of
# one here would override every preset's, so they are not listed; set one beside the learner to change it.
sail_agent:
  ros__parameters:
    learner: "paper"  # the learner: one of sail_agent's presets (paper, dqfd, margin, bc, bc_td, bc_takeover)
    boats: [teacher, robot1, robot2]  # every boat the agent serves, in update order
    teacher_boats: [teacher]  # boats driven by the teacher (their applied actions teach Q)
    mode: "realtime"  # stepping mode of the sim (QoS of the per-frame streams)
    state_size: 72  # length of every state vector; other lengths are dropped
    m: 100  # number of Voronoi generators (discrete states)
    alpha: 0.001  # learning rate
    gamma: 0.999  # discount per frame
    epsilon: 0.1  # probability of a softmax instead of a greedy choice
    beta: 0.1  # softmax inverse temperature (1/reward unit)
    discretiser: "random"  # how generators are chosen from the recorded states
    kmeans_iterations: 20  # Lloyd iterations of k-means
    record_rounds: 1  # teacher rounds recorded before partitioning
    teach_rounds: 10  # teacher rounds per teaching phase
    anchor_steps: 500000  # frames per anchor phase
    total_steps: 3000000  # frames until the schedule is done
    measure_every_steps: 10000  # window of the summed-reward measurement
    seed: 0  # seed of the agent's random generator
    evaluate: false  # greedy acting without updates or schedule (needs resume from a checkpoint)
    reaction_steps: 0  # dqfd: the teacher's reaction time, frames: a demonstration's state is labelled with the action applied this many frames later (a person: about 0.25 s; the scripted teacher: 0)
    hidden_units: 64  # dqfd: ReLU units of the hidden layer
    batch_size: 64  # dqfd: demonstrations (and robot transitions) per update
    pretrain_updates: 4000  # dqfd: updates on the demonstrations when recording ends
    target_update_updates: 1000  # dqfd: updates between target-network copies
    replay_capacity: 200000  # dqfd: robot transitions kept
    margin_weight: 1.0  # dqfd: weight of the demonstrations' loss
    margin: 0.8  # dqfd: large margin of the teacher's action (scaled reward units)
    reward_scale: 0.001  # dqfd: factor of the rewards in the TD targets
    checkpoint_path: ""  # checkpoint file ('' = no checkpoints)
    checkpoint_interval_steps: 100000  # frames between periodic checkpoints (0 = only on shutdown and on request)
    resume: false  # load checkpoint_path at start if it exists (it must match these parameters and the world)
    missing_boat_timeout_s: 0.5  # steady-clock time after a frame's first message after which it goes on without the boats still missing
    service_timeout_s: 1.0  # steady-clock time a set_anchored call waits for its reply before it is sent again
    anchoring: true  # whether the boats' world anchors them (a sim's <boat>/set_anchored and <boat>/anchored); false on a real boat, whose boats always sail
    service_retries: 2  # times a set_anchored call without a reply is sent again before its frame goes on without it (the next frame asks again)
