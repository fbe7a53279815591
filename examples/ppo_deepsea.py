"""PPO on ige's DeepSea in one file, in the style of CleanRL's ppo.py.

The environment is `ige.vector.make("ige:DeepSea-v0", ...)`: the whole batch of DeepSea grids is
stepped in one C++ call. DeepSea (the paper's variant): the agent starts top-left on an N x N grid
and every action moves it one row down, 'down' (0) keeping its column and 'down-right' (1) also
moving it one column right; entering the bottom row ends the episode with +1 in the bottom-right
cell and -1 anywhere else. A random policy succeeds with probability 2^-(N-1) (1 in 128 at N=8),
so the batch of envs is what finds the goal: PPO alone has no drive to explore, and once its
policy narrows before it has seen enough successes it never finds the goal again. The defaults
(N=8, 256 envs, 200k steps, about 10 s on 2 cores) solved 30 seeds of 30; at N=10, 512 envs and
400k steps, 3 seeds of 10 collapsed: that is what the intrinsic rewards of `ige train --method
ige|count|rnd` are for. Observations are (agent_x, agent_y, goal_x, goal_y) scaled to [0, 1].

Run (PyTorch from Debian's python3-torch; no Gymnasium needed):

    PYTHONPATH=build/python /usr/bin/python3 examples/ppo_deepsea.py
    PYTHONPATH=build/python /usr/bin/python3 examples/ppo_deepsea.py --size 8 --seed 3

It prints a line every few updates and, at the end, the greedy policy's success rate on
--eval-envs fresh episodes ("greedy_success_rate=..."), exiting 0 whether it solved the task
or not. The same algorithm, in C++ and without Python in the loop, is `ige train --method rl`.
"""
import argparse
import random
import time

import numpy as np
import torch
import torch.nn as nn
import torch.optim as optim
from torch.distributions.categorical import Categorical

import ige


def parse_args():
    # fmt: off
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seed", type=int, default=1,
        help="seed of the experiment (torch, numpy, random and the envs' resets)")
    p.add_argument("--torch-deterministic", type=lambda x: x.lower() in ("1", "true", "yes"),
        default=True, help="if toggled, `torch.backends.cudnn.deterministic=True`")
    p.add_argument("--size", type=int, default=8,
        help="DeepSea's grid size N (episodes are N-1 steps)")
    p.add_argument("--threads", type=int, default=2,
        help="threads ige steps the envs on")

    # Algorithm specific arguments
    p.add_argument("--total-timesteps", type=int, default=200_000,
        help="total env steps of the experiment")
    p.add_argument("--learning-rate", type=float, default=1e-3,
        help="the learning rate of the optimizer")
    p.add_argument("--num-envs", type=int, default=256,
        help="the number of parallel game environments")
    p.add_argument("--num-steps", type=int, default=16,
        help="the number of steps to run in each environment per policy rollout")
    p.add_argument("--anneal-lr", type=lambda x: x.lower() in ("1", "true", "yes"), default=True,
        help="toggle learning rate annealing for policy and value networks")
    p.add_argument("--gamma", type=float, default=0.99,
        help="the discount factor gamma")
    p.add_argument("--gae-lambda", type=float, default=0.95,
        help="the lambda for the general advantage estimation")
    p.add_argument("--num-minibatches", type=int, default=4,
        help="the number of mini-batches")
    p.add_argument("--update-epochs", type=int, default=4,
        help="the K epochs to update the policy")
    p.add_argument("--norm-adv", type=lambda x: x.lower() in ("1", "true", "yes"), default=True,
        help="toggles advantages normalization")
    p.add_argument("--clip-coef", type=float, default=0.2,
        help="the surrogate clipping coefficient")
    p.add_argument("--clip-vloss", type=lambda x: x.lower() in ("1", "true", "yes"), default=True,
        help="toggles whether or not to use a clipped loss for the value function, as per the "
             "paper")
    p.add_argument("--ent-coef", type=float, default=0.01,
        help="coefficient of the entropy")
    p.add_argument("--vf-coef", type=float, default=0.5,
        help="coefficient of the value function")
    p.add_argument("--max-grad-norm", type=float, default=0.5,
        help="the maximum norm for the gradient clipping")
    p.add_argument("--target-kl", type=float, default=None,
        help="the target KL divergence threshold")

    # Evaluation
    p.add_argument("--eval-envs", type=int, default=64,
        help="fresh episodes the final greedy policy plays")
    p.add_argument("--log-every", type=int, default=10,
        help="print a progress line every N updates")
    args = p.parse_args()
    # fmt: on
    args.batch_size = int(args.num_envs * args.num_steps)
    args.minibatch_size = int(args.batch_size // args.num_minibatches)
    args.num_updates = max(1, args.total_timesteps // args.batch_size)
    return args


def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    """Separate actor and critic MLPs, 64 tanh units twice, as CleanRL's ppo.py."""

    def __init__(self, obs_dim, n_actions):
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 1), std=1.0),
        )
        self.actor = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, n_actions), std=0.01),
        )

    def get_value(self, x):
        return self.critic(x)

    def get_action_and_value(self, x, action=None):
        logits = self.actor(x)
        probs = Categorical(logits=logits)
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action), probs.entropy(), self.critic(x)


def greedy_success_rate(agent, args):
    """Plays one episode in each of --eval-envs fresh envs with the argmax action."""
    envs = ige.vector.make("ige:DeepSea-v0", num_envs=args.eval_envs, threads=args.threads,
                           size=args.size, final_info=False)
    obs, _ = envs.reset(seed=args.seed + 1_000_000)  # other seeds than training's
    done = np.zeros(args.eval_envs, dtype=bool)
    success = np.zeros(args.eval_envs, dtype=bool)
    with torch.no_grad():
        while not done.all():
            # obs is a read-only view into ige's buffer: torch.tensor copies it.
            logits = agent.actor(torch.tensor(obs))
            obs, _, term, trunc, _ = envs.step(logits.argmax(dim=1).numpy())
            ended = (term | trunc) & ~done
            # envs.successes: whether the episode that ended in this step reached the goal.
            success[ended] = envs.successes[ended]
            done |= ended
    envs.close()
    return success.mean()


if __name__ == "__main__":
    args = parse_args()
    start_time = time.time()

    # TRY NOT TO MODIFY: seeding
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)
    torch.backends.cudnn.deterministic = args.torch_deterministic
    torch.set_num_threads(1)  # tiny networks: one thread is fastest, and leaves the other to ige
    device = torch.device("cpu")

    # env setup: one C++ batch of --num-envs DeepSea grids. final_info=False: we read the
    # finished episodes from envs.successes instead of building info dicts.
    envs = ige.vector.make("ige:DeepSea-v0", num_envs=args.num_envs, threads=args.threads,
                           size=args.size, final_info=False)
    obs_dim = envs.single_observation_space.shape[0]
    n_actions = envs.single_action_space.n
    print(f"DeepSea size={args.size}: obs {envs.single_observation_space}, actions "
          f"{envs.action_names}, {args.num_envs} envs x {args.num_steps} steps per update, "
          f"{args.num_updates} updates")

    agent = Agent(obs_dim, n_actions).to(device)
    optimizer = optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    # ALGO Logic: Storage setup
    obs = torch.zeros((args.num_steps, args.num_envs, obs_dim)).to(device)
    actions = torch.zeros((args.num_steps, args.num_envs), dtype=torch.long).to(device)
    logprobs = torch.zeros((args.num_steps, args.num_envs)).to(device)
    rewards = torch.zeros((args.num_steps, args.num_envs)).to(device)
    dones = torch.zeros((args.num_steps, args.num_envs)).to(device)
    values = torch.zeros((args.num_steps, args.num_envs)).to(device)

    # TRY NOT TO MODIFY: start the game
    global_step = 0
    # reset(seed=s) seeds env i with s + i. The arrays ige returns are read-only views of its own
    # buffers, overwritten by the next step: torch.tensor(...) copies them into our storage.
    next_obs_np, _ = envs.reset(seed=args.seed)
    next_obs = torch.tensor(next_obs_np).to(device)
    next_done = torch.zeros(args.num_envs).to(device)
    # The training episodes' outcomes since the last progress line.
    ep_count, ep_success, ep_return = 0, 0, 0.0

    for update in range(1, args.num_updates + 1):
        # Annealing the rate if instructed to do so.
        if args.anneal_lr:
            frac = 1.0 - (update - 1.0) / args.num_updates
            optimizer.param_groups[0]["lr"] = frac * args.learning_rate

        for step in range(0, args.num_steps):
            global_step += args.num_envs
            obs[step] = next_obs
            dones[step] = next_done

            # ALGO LOGIC: action logic
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
                values[step] = value.flatten()
            actions[step] = action
            logprobs[step] = logprob

            # TRY NOT TO MODIFY: execute the game and log data. A finished env resets within the
            # step, so next_obs is already the next episode's first observation (as Gymnasium's
            # vector envs); DeepSea has no time limit, so truncated stays False here.
            next_obs_np, reward, terminated, truncated, _ = envs.step(action.numpy())
            done = np.logical_or(terminated, truncated)
            rewards[step] = torch.tensor(reward).to(device).view(-1)
            next_obs = torch.tensor(next_obs_np).to(device)
            next_done = torch.tensor(done, dtype=torch.float32).to(device)
            if done.any():
                # DeepSea's only reward is the last step's, so the episode's return is `reward`.
                ep_count += int(done.sum())
                ep_success += int(envs.successes[done].sum())
                ep_return += float(reward[done].sum())

        # bootstrap value if not done
        with torch.no_grad():
            next_value = agent.get_value(next_obs).reshape(1, -1)
            advantages = torch.zeros_like(rewards).to(device)
            lastgaelam = 0
            for t in reversed(range(args.num_steps)):
                if t == args.num_steps - 1:
                    nextnonterminal = 1.0 - next_done
                    nextvalues = next_value
                else:
                    nextnonterminal = 1.0 - dones[t + 1]
                    nextvalues = values[t + 1]
                delta = rewards[t] + args.gamma * nextvalues * nextnonterminal - values[t]
                advantages[t] = lastgaelam = (
                    delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam)
            returns = advantages + values

        # flatten the batch
        b_obs = obs.reshape((-1, obs_dim))
        b_logprobs = logprobs.reshape(-1)
        b_actions = actions.reshape(-1)
        b_advantages = advantages.reshape(-1)
        b_returns = returns.reshape(-1)
        b_values = values.reshape(-1)

        # Optimizing the policy and value network
        b_inds = np.arange(args.batch_size)
        clipfracs = []
        for epoch in range(args.update_epochs):
            np.random.shuffle(b_inds)
            for start in range(0, args.batch_size, args.minibatch_size):
                end = start + args.minibatch_size
                mb_inds = b_inds[start:end]

                _, newlogprob, entropy, newvalue = agent.get_action_and_value(
                    b_obs[mb_inds], b_actions[mb_inds])
                logratio = newlogprob - b_logprobs[mb_inds]
                ratio = logratio.exp()

                with torch.no_grad():
                    # calculate approx_kl http://joschu.net/blog/kl-approx.html
                    old_approx_kl = (-logratio).mean()
                    approx_kl = ((ratio - 1) - logratio).mean()
                    clipfracs += [((ratio - 1.0).abs() > args.clip_coef).float().mean().item()]

                mb_advantages = b_advantages[mb_inds]
                if args.norm_adv:
                    mb_advantages = (mb_advantages - mb_advantages.mean()) / (
                        mb_advantages.std() + 1e-8)

                # Policy loss
                pg_loss1 = -mb_advantages * ratio
                pg_loss2 = -mb_advantages * torch.clamp(ratio, 1 - args.clip_coef,
                                                        1 + args.clip_coef)
                pg_loss = torch.max(pg_loss1, pg_loss2).mean()

                # Value loss
                newvalue = newvalue.view(-1)
                if args.clip_vloss:
                    v_loss_unclipped = (newvalue - b_returns[mb_inds]) ** 2
                    v_clipped = b_values[mb_inds] + torch.clamp(
                        newvalue - b_values[mb_inds], -args.clip_coef, args.clip_coef)
                    v_loss_clipped = (v_clipped - b_returns[mb_inds]) ** 2
                    v_loss_max = torch.max(v_loss_unclipped, v_loss_clipped)
                    v_loss = 0.5 * v_loss_max.mean()
                else:
                    v_loss = 0.5 * ((newvalue - b_returns[mb_inds]) ** 2).mean()

                entropy_loss = entropy.mean()
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef

                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()

            if args.target_kl is not None and approx_kl > args.target_kl:
                break

        y_pred, y_true = b_values.numpy(), b_returns.numpy()
        var_y = np.var(y_true)
        explained_var = np.nan if var_y == 0 else 1 - np.var(y_true - y_pred) / var_y

        # What CleanRL writes to TensorBoard, printed every --log-every updates.
        if update % args.log_every == 0 or update == args.num_updates:
            sps = int(global_step / (time.time() - start_time))
            if ep_count:
                ep_line = (f"episodes={ep_count} success={ep_success / ep_count:.3f} "
                           f"return={ep_return / ep_count:+.3f}")
            else:
                ep_line = "episodes=0"
            print(f"update={update} global_step={global_step} {ep_line} "
                  f"policy_loss={pg_loss.item():.4f} value_loss={v_loss.item():.4f} "
                  f"entropy={entropy_loss.item():.3f} approx_kl={approx_kl.item():.4f} "
                  f"clipfrac={np.mean(clipfracs):.3f} explained_variance={explained_var:.3f} "
                  f"SPS={sps}", flush=True)
            ep_count, ep_success, ep_return = 0, 0, 0.0

    envs.close()
    rate = greedy_success_rate(agent, args)
    print(f"trained {global_step} env steps in {time.time() - start_time:.1f} s")
    print(f"greedy_success_rate={rate:.3f} over {args.eval_envs} episodes (DeepSea size "
          f"{args.size})")
