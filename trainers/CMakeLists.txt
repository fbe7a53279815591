# Trainers come with the training issue: PPO, intrinsic rewards, evaluation.
