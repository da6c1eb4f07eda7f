import { type RunState, stateLabel } from "./states";

export function StateBadge({ state }: { state: RunState }) {
  return <span className={`badge state-${state}`}>{stateLabel[state]}</span>;
}
