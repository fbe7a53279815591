#pragma once
/// The observation encoding: how a rollout's observations reach the actor and the critic, behind
/// one interface so that PPO's collection and update never ask which it is.
///   dense    each row's obs_dim floats, normalised (any env)
///   one-hot  each row as the column of its single 1 (bsuite DeepSea's grid, VecEnv::
///            OneHotObservations, ppo.one_hot_rows): what the dense rows would compute, from
///            rows + inputs values instead of rows x inputs
/// An encoding keeps the rollout's network inputs (what the rows normalised to at their step), runs
/// the batched forwards of collection, and the forward and backward of each update chunk. The
/// trainer reads the training env's observations here and in its collection (collect.cpp) only.
#include <cstddef>
#include <memory>
#include <span>
#include <utility>
#include <vector>

#include "engine/comm.hpp"
#include "engine/executor.hpp"
#include "engine/vecenv.hpp"
#include "trainers/config.hpp"
#include "trainers/mlp.hpp"
#include "trainers/policy.hpp"

namespace ige::train {

/// [begin, end) ranges of a flat parameter (or gradient) array, ascending.
using IndexRanges = std::vector<std::pair<size_t, size_t>>;

/// The parameters whose gradient and Adam moments can be nonzero, in the actor's, the critic's
/// and the update's gradient's ([actor | critic]) indices. Adam and the gradient norm take only
/// these: the same bits as over every parameter, as the others are exactly 0.
struct ActiveParams {
  IndexRanges actor, critic, gradient;
};

class ObservationEncoding {
 public:
  virtual ~ObservationEncoding() = default;

  // Collection.
  /// The env's observations now as rollout step `step`'s rows: added to the normaliser's
  /// statistics, normalised, kept, and run through the actor and the critic (logits and values
  /// of every env; with `comm`, a collective as forward_batch).
  virtual void forward_step(const VecEnv& env, int step, ActorCritic& ac, ForwardWork& work,
                            std::span<float> logits, std::span<float> values, Comm* comm) = 0;
  /// The env's observations now (s_T, after the rollout's last step), normalised with the
  /// statistics as they are and run through both networks; not kept.
  virtual void forward_next(const VecEnv& env, const ActorCritic& ac, ForwardWork& work,
                            std::span<float> logits, std::span<float> values, Comm* comm) = 0;

  // The update. Its gradient is laid out [actor params | critic params | scratch].
  /// Floats of the gradient's scratch after the two networks' parameters.
  virtual size_t gradient_scratch() const = 0;
  /// Before a minibatch of `chunks` chunks: what its rows share (one-hot: layer 0's product of
  /// each step's base row).
  virtual void begin_minibatch(const ActorCritic& ac, size_t chunks) = 0;
  /// Chunk `chunk` of the minibatch: the actor's and the critic's forward over rollout rows
  /// `rows` (as the rows were normalised at their own step).
  virtual void forward_rows(const ActorCritic& ac, int chunk, std::span<const int> rows,
                            MlpWork& actor, MlpWork& critic) = 0;
  /// Its backward: adds d(loss)/d(params) of d(loss)/d(logits) `dlogits` and d(loss)/d(values)
  /// `dvalues` to `grad` (the chunk's buffer), except the sparse blocks.
  virtual void backward_rows(const ActorCritic& ac, int chunk, MlpWork& actor, MlpWork& critic,
                             const Mat& dlogits, const Mat& dvalues,
                             std::span<float> grad) const = 0;
  /// Blocks of the gradient backward_rows never writes (chunked_grad's `sparse`), and chunk
  /// `chunk`'s part of them, added to the running sum `acc` in chunk order.
  virtual std::span<const std::pair<size_t, size_t>> sparse_blocks() const = 0;
  virtual void add_sparse(const ActorCritic& ac, int chunk, const MlpWork& actor,
                          const MlpWork& critic, std::span<float> acc) const = 0;
  /// After the chunks' ordered sum: the parameters' gradient completed from the scratch.
  virtual void finish_gradient(const ActorCritic& ac, std::span<float> grad) const = 0;
  virtual const ActiveParams& active_params() const = 0;

  /// After a saved training state was restored into `ac` and the optimisers: what the encoding
  /// derives from them (one-hot: the columns seen so far).
  virtual void restored(const ActorCritic& ac, const Adam& actor_adam, const Adam& critic_adam) {}
};

/// Rows of `steps` x `env.num_envs()`: the one-hot encoding when ppo.one_hot_rows and the env's
/// rows are one-hot now (a collective on a DistributedVecEnv), else the dense one.
std::unique_ptr<ObservationEncoding> make_encoding(const VecEnv& env, const ActorCritic& ac,
                                                   const PpoConfig& ppo, Executor& exec);
/// The dense encoding (any env).
std::unique_ptr<ObservationEncoding> make_dense_encoding(const ActorCritic& ac, int steps,
                                                         int num_envs, int chunk_rows,
                                                         Executor& exec);

}  // namespace ige::train
