#pragma once
// Overloaded: one lambda per alternative for std::visit. Where behaviour depends on which
// alternative a variant holds (the motion type, the service's request kind), visit it with one
// lambda per alternative named by type, never a generic catch-all and never by index, so that a
// new alternative is a compile error at every place that must decide (CONTRIBUTING.md).
namespace swept {

template <typename... Fs>
struct Overloaded : Fs... {
  using Fs::operator()...;
};
template <typename... Fs>
Overloaded(Fs...) -> Overloaded<Fs...>;

}  // namespace swept
