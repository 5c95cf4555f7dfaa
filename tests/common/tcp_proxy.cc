#include "tests/common/tcp_proxy.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

namespace tdbn::testing {
namespace {

void Reset(int fd) {
  linger l = {1, 0};
  setsockopt(fd, SOL_SOCKET, SO_LINGER, &l, sizeof(l));
  close(fd);
}

}  // namespace

TcpProxy::TcpProxy(int target_port) : target_port_(target_port) {
  listen_fd_ = socket(AF_INET, SOCK_STREAM, 0);
  int one = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  sockaddr_in addr = {};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 ||
      listen(listen_fd_, 64) != 0) {
    std::perror("TcpProxy: bind/listen");
    std::abort();
  }
  socklen_t len = sizeof(addr);
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&addr), &len);
  port_ = ntohs(addr.sin_port);
  if (pipe(wake_) != 0) std::abort();
  thread_ = std::thread([this] { Run(); });
}

TcpProxy::~TcpProxy() {
  stop_ = true;
  char c = 0;
  (void)!write(wake_[1], &c, 1);
  thread_.join();
  close(listen_fd_);
  close(wake_[0]);
  close(wake_[1]);
}

void TcpProxy::ResetAll() {
  reset_ = true;
  char c = 0;
  (void)!write(wake_[1], &c, 1);
  while (reset_) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void TcpProxy::BlackholeAll() {
  blackhole_ = true;
  char c = 0;
  (void)!write(wake_[1], &c, 1);
  while (blackhole_) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void TcpProxy::DropRepliesAll() {
  drop_replies_ = true;
  char c = 0;
  (void)!write(wake_[1], &c, 1);
  while (drop_replies_) std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

void TcpProxy::Run() {
  std::vector<std::pair<int, int>> pairs;  // (client side, server side)
  std::vector<bool> dropping;              // per pair: blackholed
  std::vector<bool> dropping_replies;      // per pair: what the server sends is dropped
  std::vector<int> hung;                   // the open sides of blackholed pairs whose peer left
  char buffer[65536];
  while (!stop_) {
    std::vector<pollfd> fds = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    for (const auto& [a, b] : pairs) {
      fds.push_back({a, POLLIN, 0});
      fds.push_back({b, POLLIN, 0});
    }
    if (poll(fds.data(), fds.size(), 100) < 0) continue;
    if (fds[1].revents & POLLIN) {
      char c;
      (void)!read(wake_[0], &c, 1);
    }
    if (reset_) {
      for (const auto& [a, b] : pairs) {
        Reset(a);
        Reset(b);
      }
      pairs.clear();
      dropping.clear();
      dropping_replies.clear();
      reset_ = false;
      continue;
    }
    if (blackhole_) {
      dropping.assign(pairs.size(), true);
      blackhole_ = false;
      continue;
    }
    if (drop_replies_) {
      dropping_replies.assign(pairs.size(), true);
      drop_replies_ = false;
      continue;
    }
    // Only the pairs that were polled have entries in fds; one accepted below waits a round.
    const size_t polled = pairs.size();
    if (fds[0].revents & POLLIN) {
      int client = accept(listen_fd_, nullptr, nullptr);
      if (client >= 0) {
        int server = socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in addr = {};
        addr.sin_family = AF_INET;
        addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        addr.sin_port = htons(static_cast<uint16_t>(target_port_));
        if (connect(server, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0) {
          int one = 1;
          setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
          setsockopt(server, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
          pairs.emplace_back(client, server);
          dropping.push_back(false);
          dropping_replies.push_back(false);
          ++accepted_;
        } else {
          close(server);
          Reset(client);
        }
      }
    }
    std::vector<size_t> dead;
    std::vector<int> dead_side;  // the fd that closed or failed
    for (size_t i = 0; i < polled; ++i) {
      for (int side = 0; side < 2; ++side) {
        const pollfd& p = fds[2 + 2 * i + side];
        if (!(p.revents & (POLLIN | POLLHUP | POLLERR))) continue;
        const int from = side == 0 ? pairs[i].first : pairs[i].second;
        const int to = side == 0 ? pairs[i].second : pairs[i].first;
        const ssize_t n = read(from, buffer, sizeof(buffer));
        bool ok = n > 0;
        const bool drop = dropping[i] || (side == 1 && dropping_replies[i]);
        for (ssize_t off = 0; ok && !drop && off < n;) {
          const ssize_t w = write(to, buffer + off, static_cast<size_t>(n - off));
          if (w <= 0) ok = false;
          off += w;
        }
        if (!ok) {
          dead.push_back(i);
          dead_side.push_back(from);
          break;
        }
      }
    }
    for (size_t d = dead.size(); d-- > 0;) {
      const auto it = dead.begin() + static_cast<std::ptrdiff_t>(d);
      if (dropping[*it]) {
        // A dead path tells the other side nothing: its connection stays open, unanswered.
        const int other = dead_side[d] == pairs[*it].first ? pairs[*it].second : pairs[*it].first;
        close(dead_side[d]);
        hung.push_back(other);
      } else {
        close(pairs[*it].first);
        close(pairs[*it].second);
      }
      pairs.erase(pairs.begin() + static_cast<std::ptrdiff_t>(*it));
      dropping.erase(dropping.begin() + static_cast<std::ptrdiff_t>(*it));
      dropping_replies.erase(dropping_replies.begin() + static_cast<std::ptrdiff_t>(*it));
    }
  }
  for (const auto& [a, b] : pairs) {
    close(a);
    close(b);
  }
  for (int fd : hung) close(fd);
}

}  // namespace tdbn::testing
