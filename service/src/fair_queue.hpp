#pragma once
// FairQueue: requests wait here between the DDS reader and the worker. Each client has its own
// FIFO (so a client's requests run in the order it sent them: an upload before the evaluation
// that uses it), and the worker takes from the clients round-robin, so one client sending a
// thousand requests delays another client's next request by at most one request per waiting
// client. Bounded in total and per client; push refuses rather than blocks, so the caller can
// answer RESOURCE_EXHAUSTED at once. Several workers use take()/done() instead of pop(): a client
// whose request is in progress is out of the rotation until done(), so that its requests still run
// one at a time and in order.
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace swept::service {

template <typename T>
class FairQueue {
 public:
  FairQueue(size_t total_limit, size_t per_client_limit) : total_limit_(total_limit), per_client_limit_(per_client_limit) {}

  enum class PushResult { Queued, QueueFull, ClientFull, Closed };

  /// Moves `item` in only when it is queued, so that the caller still holds it to answer a refusal.
  PushResult push(const std::string& client, T&& item) {
    std::lock_guard lock(mutex_);
    if (closed_) return PushResult::Closed;
    if (size_ >= total_limit_) return PushResult::QueueFull;
    auto& fifo = per_client_[client];
    if (fifo.size() >= per_client_limit_) return PushResult::ClientFull;
    if (fifo.empty() && !busy_.count(client)) turn_.push_back(client);
    fifo.push_back(std::move(item));
    ++size_;
    ready_.notify_one();
    return PushResult::Queued;
  }

  /// Blocks until an item is there (taken from the next client in turn) or the queue is closed
  /// and empty (nullopt).
  std::optional<T> pop() {
    std::unique_lock lock(mutex_);
    ready_.wait(lock, [&] { return !turn_.empty() || closed_; });
    if (turn_.empty()) return std::nullopt;
    const std::string client = std::move(turn_.front());
    turn_.pop_front();
    auto it = per_client_.find(client);
    T item = std::move(it->second.front());
    it->second.pop_front();
    if (it->second.empty()) {
      per_client_.erase(it);
    } else {
      turn_.push_back(client);
    }
    --size_;
    return item;
  }

  /// As pop(), and sets `client` to whose item it is: that client takes no further turn until
  /// done(client), so no two of its items are out at once. For several workers.
  std::optional<T> take(std::string& client) {
    std::unique_lock lock(mutex_);
    ready_.wait(lock, [&] { return !turn_.empty() || closed_; });
    if (turn_.empty()) return std::nullopt;
    client = std::move(turn_.front());
    turn_.pop_front();
    auto it = per_client_.find(client);
    T item = std::move(it->second.front());
    it->second.pop_front();
    if (it->second.empty()) per_client_.erase(it);
    busy_.insert(client);
    --size_;
    return item;
  }

  /// As take(), without waiting: nullopt when no client with a waiting item is in turn. The
  /// batching worker (Vulkan) adds what is ready to the batch it took one item for.
  std::optional<T> takeReady(std::string& client) {
    std::unique_lock lock(mutex_);
    if (turn_.empty() || closed_) return std::nullopt;
    client = std::move(turn_.front());
    turn_.pop_front();
    auto it = per_client_.find(client);
    T item = std::move(it->second.front());
    it->second.pop_front();
    if (it->second.empty()) per_client_.erase(it);
    busy_.insert(client);
    --size_;
    return item;
  }

  /// The item take() gave out for `client` is finished: the client's next item may be taken.
  void done(const std::string& client) {
    std::lock_guard lock(mutex_);
    busy_.erase(client);
    if (per_client_.count(client)) {
      turn_.push_back(client);
      ready_.notify_one();
    }
  }

  /// Refuses further pushes, wakes pop(), and hands back every item still waiting (in the order
  /// they would have run) so the caller can answer each.
  std::vector<T> close() {
    std::lock_guard lock(mutex_);
    closed_ = true;
    std::vector<T> left;
    while (!turn_.empty()) {
      const std::string client = std::move(turn_.front());
      turn_.pop_front();
      auto it = per_client_.find(client);
      left.push_back(std::move(it->second.front()));
      it->second.pop_front();
      if (it->second.empty()) {
        per_client_.erase(it);
      } else {
        turn_.push_back(client);
      }
    }
    for (auto& [client, fifo] : per_client_)  // clients out of the rotation, with a request in progress
      for (auto& item : fifo) left.push_back(std::move(item));
    per_client_.clear();
    size_ = 0;
    ready_.notify_all();
    return left;
  }

  size_t size() const {
    std::lock_guard lock(mutex_);
    return size_;
  }
  size_t totalLimit() const { return total_limit_; }
  size_t perClientLimit() const { return per_client_limit_; }

 private:
  const size_t total_limit_, per_client_limit_;
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  std::map<std::string, std::deque<T>> per_client_;
  std::deque<std::string> turn_;  // clients with waiting items and none taken, next first
  std::set<std::string> busy_;     // clients with an item taken and not done
  size_t size_ = 0;
  bool closed_ = false;
};

}  // namespace swept::service
