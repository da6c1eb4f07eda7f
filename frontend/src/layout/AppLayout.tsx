import { useQuery, useQueryClient } from "@tanstack/react-query";
import { NavLink, Outlet } from "react-router-dom";

import { meQuery } from "../auth/queries";
import { canReadUsers } from "../auth/roles";
import { clearToken } from "../auth/session";

export function AppLayout() {
  const queryClient = useQueryClient();
  const me = useQuery(meQuery());

  function logOut() {
    clearToken();
    queryClient.clear();
  }

  return (
    <>
      <header className="topbar">
        <span className="brand">Gausslab</span>
        <nav aria-label="Main">
          <NavLink to="/" end>Dashboard</NavLink>
          <NavLink to="/coil-systems">Coil systems</NavLink>
          <NavLink to="/sites">Sites</NavLink>
          <NavLink to="/instruments">Instruments</NavLink>
          <NavLink to="/runs">Runs</NavLink>
          <NavLink to="/certificates">Certificates</NavLink>
          <NavLink to="/comparisons">Comparisons</NavLink>
          <NavLink to="/budget-templates">Budgets</NavLink>
          <NavLink to="/audit">Audit trail</NavLink>
          <NavLink to="/verify">Verify a certificate</NavLink>
          {canReadUsers(me.data?.role) && <NavLink to="/users">Users</NavLink>}
          <NavLink to="/tokens">API tokens</NavLink>
        </nav>
        <span className="user">
          {me.data && (
            <span className="muted">
              {me.data.email} ({me.data.role})
            </span>
          )}
          <button type="button" className="secondary" onClick={logOut}>
            Log out
          </button>
        </span>
      </header>
      <main>
        <Outlet />
      </main>
    </>
  );
}
