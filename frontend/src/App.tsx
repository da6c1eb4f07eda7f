import { Navigate, Route, Routes } from "react-router-dom";

import { LoginPage } from "./auth/LoginPage";
import { RequireAuth } from "./auth/RequireAuth";
import { CoilSystemListPage } from "./lab/CoilSystemListPage";
import { CoilSystemPage } from "./lab/CoilSystemPage";
import { AppLayout } from "./layout/AppLayout";
import { ImportRecordPage } from "./runs/ImportRecordPage";
import { RunListPage } from "./runs/RunListPage";
import { RunPage } from "./runs/RunPage";

export function App() {
  return (
    <Routes>
      <Route path="/login" element={<LoginPage />} />
      <Route
        element={
          <RequireAuth>
            <AppLayout />
          </RequireAuth>
        }
      >
        <Route index element={<Navigate to="/coil-systems" replace />} />
        <Route path="coil-systems" element={<CoilSystemListPage />} />
        <Route path="coil-systems/:coilSystemId" element={<CoilSystemPage />} />
        <Route path="runs" element={<RunListPage />} />
        <Route path="runs/import" element={<ImportRecordPage />} />
        <Route path="runs/:runId" element={<RunPage />} />
        <Route path="*" element={<NotFound />} />
      </Route>
    </Routes>
  );
}

function NotFound() {
  return (
    <>
      <h1>Page not found</h1>
      <p>There is nothing at this address.</p>
    </>
  );
}
